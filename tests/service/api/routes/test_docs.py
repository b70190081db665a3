"""/docs and /redoc load nothing from outside the server: their scripts and styles are the package's
own copies (FastAPI's defaults fetch them from a CDN, and the pages were blank without internet)."""

import re


def test_the_documentation_pages_load_only_what_the_server_serves(client):
    for page, needs in (("/docs", ("swagger-ui-bundle.js", "swagger-ui.css")), ("/redoc", ("redoc.standalone.js",))):
        r = client.get(page)
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html"), page
        html = r.text
        external = re.findall(r"""(?:src|href)=["'](https?://[^"']+)""", html) + re.findall(r"url\(['\"]?(https?://[^)'\"]+)", html)
        assert external == [], (page, external)
        assert "fonts.googleapis" not in html and "cdn.jsdelivr" not in html, page
        assets = re.findall(r"""(?:src|href)=["'](/static/[^"']+)""", html) + re.findall(r"""url: ?['"](/static/[^'"]+)""", html)
        assert all(any(a.endswith(n) for a in assets) for n in needs), (page, assets)
        for a in assets:
            got = client.get(a)
            assert got.status_code == 200 and len(got.content) > 500, a
            kind = "javascript" if a.endswith(".js") else "css" if a.endswith(".css") else "image"
            assert kind in got.headers["content-type"], (a, got.headers["content-type"])
    assert client.get("/openapi.json").json()["info"]["title"] == "hopper-rrt"
