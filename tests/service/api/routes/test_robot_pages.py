"""The dashboard shows each row's robot, filters by it (?robot=) and its forms choose one (the stored robots)."""

import re

from db.records import JobKind


def test_the_pages_show_filter_and_offer_the_robots(client):
    small = client.post("/robots", json={"preset": "small"}).json()
    store = client.app.state.context.store
    mine = store.jobs.create(kind=JobKind.OPTIMISE, parameters={"fixed_points": []}, robot_id=small["id"]).id
    theirs = store.jobs.create(kind=JobKind.OPTIMISE, parameters={"fixed_points": []}).id
    everything = client.get("/ui/jobs").text
    assert f'data-job="{mine}"' in everything and f'data-job="{theirs}"' in everything
    assert 'data-robot="small"' in everything and 'data-robot="paper"' in everything
    # the filter and both submission forms offer every stored robot
    assert len(re.findall(r'<option value="small"', everything)) == 3
    only = client.get("/ui/jobs", params={"robot": "small"}).text
    assert f'data-job="{mine}"' in only and f'data-job="{theirs}"' not in only
    fragment = client.get("/ui/jobs", params={"robot": "paper", "fragment": "true"}).text
    assert f'data-job="{theirs}"' in fragment and f'data-job="{mine}"' not in fragment
    for path in ("/ui/policies", "/ui/plans", "/ui/executions", "/ui/benchmark"):
        r = client.get(path, params={"robot": "small"})
        assert r.status_code == 200 and '<option value="small" selected>' in r.text, path
        assert client.get(path, params={"robot": "ghost"}).status_code == 404, path
    # the plan page draws the chosen robot's plane and starts from the paper's first scenario mapped onto it
    plan_page = client.get("/ui/plan", params={"robot": "small"}).text
    assert '<input type="hidden" name="robot" value="small">' in plan_page
    assert '"y": [0.5, 1.0]' in plan_page and '"min_height": 0.5' in plan_page
    assert 'name="start_y" value="0.65"' in plan_page
    assert '"y": [1.0, 2.0]' in client.get("/ui/plan").text
