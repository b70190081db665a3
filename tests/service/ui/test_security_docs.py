"""/docs and /redoc under their Content-Security-Policy in Chromium: they still draw the API and the
browser reports no violation (a blocked script or style is a console error, which `watch` fails on)."""

from __future__ import annotations


def test_the_documentation_pages_render_under_their_csp(page, watch, ui):
    for path, shows in (("/docs", ".swagger-ui .info"), ("/redoc", "redoc h1")):
        response = page.goto(path)
        assert "frame-ancestors 'none'" in response.headers["content-security-policy"]
        page.wait_for_selector(shows)
        page.wait_for_load_state("networkidle")
        watch.check()
