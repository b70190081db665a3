"""Routes no other test reaches: GET /benchmarks/scenarios (the paper's four scenarios, each one a
benchmark accepts), and ?controller=online on the funnels routes (each controller's funnels, from real
fast-path verifications stored for both, at levels set apart)."""

import numpy as np

from tests.fitted import add_fitted
from tests.helpers import store_paper_table
from workers.funnels import verify_funnel
from workers.reference_data import PAPER_SCENARIOS


def test_the_benchmark_scenarios_are_the_papers_four_and_a_benchmark_takes_each(client):
    names = client.get("/benchmarks/scenarios").json()
    # the names of the paper's four scenarios (Fig. 6 and 7), written out here from their states
    assert names == [f"({s[0]:g}, {s[1]:g}) -> ({g[0]:g}, {g[1]:g})" for s, g, _ in PAPER_SCENARIOS]
    assert len(names) == 4
    invented = client.post("/benchmarks", json={"planners": ["rrt"], "scenarios": ["(1, 1) -> (2, 2)"], "seeds": 1})
    assert invented.status_code == 422
    for name in names:  # accepted as names (no policy yet: refused for that, not for the name)
        r = client.post("/benchmarks", json={"planners": ["rrt"], "scenarios": [name], "seeds": 1})
        assert r.status_code != 422 and "no policy" in r.json()["detail"], r.text


def test_the_funnels_routes_show_each_controllers_funnels(client):
    store = client.app.state.context.store
    store_paper_table(store)
    pid = add_fitted(store)
    points = [(2.0, 1.3), (4.0, 1.4)]
    stored = {}
    # a real fast-path verification per point, its level set per controller (the routes show what is stored)
    constant = lambda x_i, x_k: np.tile([0.3, 0.0, 0.0], (len(x_k), 1))
    for name, level in (("policy", 0.3), ("online", 0.5)):
        for fp in points:
            r = verify_funnel(constant, fp, name=name, n=300, method="fast").as_dict()
            store.funnels.upsert(policy_id=pid, job_id=None, result={**r, "c_star": level})
            stored[(name, fp)] = level
    default = client.get(f"/policies/{pid}/funnels").json()
    online = client.get(f"/policies/{pid}/funnels", params={"controller": "online"}).json()
    assert default["controller"] == "policy" and online["controller"] == "online"
    for report, name in ((default, "policy"), (online, "online")):
        got = {(f["fixed_xdot"], f["fixed_y"]): f["c_star"] for f in report["funnels"]}
        assert {f["controller"] for f in report["funnels"]} == {name}
        assert got == {fp: stored[(name, fp)] for fp in points}
    png = client.get(f"/policies/{pid}/funnels.png", params={"controller": "online"})
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert client.get(f"/policies/{pid}/funnels", params={"controller": "mpc"}).status_code == 422
