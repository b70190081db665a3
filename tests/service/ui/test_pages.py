"""Every page of the dashboard in Chromium: loads clean (no console error, no failed or cross-origin
request), and shows what the REST API says (the truth here is the API's own answer, read beside)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import httpx
import pytest

#: The pages, each with what it must show (a selector); ids resolved in the test.
PAGES = [("/ui/jobs", "#jobs-table tbody tr[data-job]"), ("/ui/jobs/1", "#fixed-points"),
         ("/ui/table", "#samples-table tbody tr[data-id]"), ("/ui/table?order=mcot&feasible=false", "#row-count"),
         ("/ui/policies", "#policies-table tr[data-policy]"), ("/ui/plan", "#plane .main-svg"),
         ("/ui/plans", "#plans-table"), ("/ui/executions", "#executions-table"), ("/ui/benchmark", "#benchmark-form"),
         ("/docs", ".swagger-ui .info"), ("/redoc", "redoc h1")]


def api(ui, method: str, path: str, **kw):
    r = httpx.request(method, ui[0] + path, timeout=60, **kw)
    assert r.status_code < 400, r.text
    return r.json()


def click_plane(page, plot: str, x: float, y: float) -> None:
    """Click the plot at data coordinates (x, y), as a user would."""
    px = page.evaluate("""([id, x, y]) => { const el = document.getElementById(id), L = el._fullLayout;
        const box = el.querySelector('.nsewdrag').getBoundingClientRect();
        return [box.left + L.xaxis.d2p(x), box.top + L.yaxis.d2p(y)]; }""", [plot, x, y])
    page.mouse.click(*px)


def plan_by_clicking(page, start, goal, planner="rrt-goal") -> str:
    page.goto("/ui/plan")
    page.wait_for_selector("#plane .nsewdrag")
    click_plane(page, "plane", *start)
    click_plane(page, "plane", *goal)
    page.select_option("#plan-form [name=planner]", planner)
    page.click("#plan-form button[type=submit]")
    page.wait_for_function("() => document.querySelector('#plan-outcome').dataset.status")
    return page.inner_text("#plan-outcome")


def test_every_page_loads_with_no_console_error_and_nothing_from_another_origin(page, watch, ui, tmp_path):
    # an execution and a benchmark in the store, so their pages draw something
    plan = api(ui, "POST", "/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "planner": "rrt-robust",
                                          "include_tree": True})
    ex = api(ui, "POST", f"/plans/{plan['id']}/executions", json={"trials": 3, "push_sigma": 0.2})
    other = api(ui, "POST", f"/plans/{plan['id']}/executions", json={"trials": 3, "push_sigma": 0.2,
                                                                     "controller": "open-loop"})
    api(ui, "POST", "/benchmarks", json={"planners": ["rrt", "rrt-goal"], "scenarios": ["(2, 1.3) -> (5, 1.3)"],
                                         "seeds": 2})
    more = [(f"/ui/executions/{ex['id']}", ".success-rate"), (f"/ui/compare?a={ex['id']}&b={other['id']}", ".success-rate"),
            (f"/ui/plan?plan_id={plan['id']}", "#plan-outcome[data-status=found]"), ("/ui/benchmark", "#box-n_steps .main-svg")]
    for n, (path, shows) in enumerate(PAGES + more):
        page.goto(path)
        page.wait_for_selector(shows)
        page.wait_for_load_state("networkidle")
        name = re.sub(r"\W+", "_", path).strip("_")
        page.screenshot(path=tmp_path / f"{n:02d}-{name}.png", full_page=True)
        watch.check()  # per page, so a failure names it
    assert len(list(tmp_path.glob("*.png"))) == len(PAGES) + len(more)
    if os.environ.get("HOPPER_SCREENSHOTS"):  # `make screenshots`: docs/usage/dashboard.md's pictures, from this test
        import shutil

        out = Path(os.environ["HOPPER_SCREENSHOTS"])
        out.mkdir(parents=True, exist_ok=True)
        for n, name in ((1, "job.png"), (13, "plan.png"), (14, "benchmark.png")):
            shutil.copy(next(tmp_path.glob(f"{n:02d}-*.png")), out / name)
    assert any("/static/plotly/plotly.min.js" in u for u in watch.requests)


def test_a_plan_made_by_clicking_start_and_goal_shows_found_its_steps_and_the_drawn_path(page, watch, ui):
    text = plan_by_clicking(page, (2.0, 1.3), (5.0, 1.3))
    plan_id = int(re.match(r"Plan (\d+): found, (\d+) steps", text).group(1))
    stored = api(ui, "GET", f"/plans/{plan_id}")
    assert f"found, {stored['n_steps']} steps" in text
    # the clicks landed where they were aimed (to the plot's pixel), and the plan drew one apex per step
    assert stored["request"]["start"] == pytest.approx([2.0, 1.3], abs=0.02)
    assert stored["request"]["goal"] == pytest.approx([5.0, 1.3], abs=0.02)
    path = page.evaluate("() => document.getElementById('plane').data.find(t => t.meta === 'path').x.length")
    assert path == stored["n_steps"] + 1
    ellipses = page.evaluate("() => document.getElementById('plane').layout.shapes.filter(s => s.type === 'circle').length")
    assert ellipses == stored["n_steps"] + 1  # each step's region of attraction, and the goal region
    assert page.url.endswith(f"/ui/plan?plan_id={plan_id}")  # reopenable


def test_an_execution_started_from_the_plan_page_shows_its_success_rate(page, watch, ui):
    plan_by_clicking(page, (2.0, 1.3), (5.0, 1.3), planner="rrt-robust")
    page.fill("#execute-form [name=trials]", "8")
    page.fill("#execute-form [name=push_sigma]", "0.2")
    page.click("#execute-form button[type=submit]")
    page.wait_for_function("() => document.querySelector('#execution-outcome').textContent.includes('success rate')",
                           timeout=60_000)
    text = page.inner_text("#execution-outcome")
    ex_id = int(re.match(r"Execution (\d+)", text).group(1))
    ex = api(ui, "GET", f"/executions/{ex_id}?include_trials=false")
    assert ex["summary"]["trials"] == 8 and ex["parameters"]["push_sigma"] == 0.2
    assert f"success rate {100 * ex['summary']['success_rate']:.1f} %" in text
    page.wait_for_selector("#trials-plot .main-svg")
    page.wait_for_function("() => document.getElementById('animation').complete")
    assert page.evaluate("() => document.getElementById('animation').naturalWidth") > 0


def test_a_job_submitted_from_the_form_appears_with_progress_and_completes(page, watch, ui):
    page.goto("/ui/jobs")
    page.fill("#optimise-form [name=fixed_points]", "3.5, 1.3")
    page.fill("#optimise-form [name=levels]", "2")
    page.fill("#optimise-form [name=angles]", "6")
    page.click("#optimise-form button[type=submit]")
    page.wait_for_function("() => /job \\d+ queued/.test(document.querySelector('#optimise-form [data-error]').textContent)")
    job_id = int(re.search(r"job (\d+)", page.inner_text("#optimise-form [data-error]")).group(1))
    row = f"#jobs-table tr[data-job='{job_id}']"
    page.wait_for_selector(row)
    assert page.get_attribute(f"{row} progress", "max") == "12"
    # the live update (every 2 s) shows it running, then completed, with no reload
    page.wait_for_selector(f"{row}[data-status=completed]", timeout=120_000)
    # the progress cell, found by its bar (a column added before it, the robot, moved it once)
    assert page.inner_text(f"{row} td:has(> progress)").strip().endswith("12 / 12")
    assert api(ui, "GET", f"/jobs/{job_id}")["status"] == "completed"
    page.goto(f"/ui/jobs/{job_id}")
    assert "hopper-rrt" in page.inner_text("#live-region") and "commit" in page.inner_text("#live-region")


def test_the_job_pages_scatter_has_a_point_for_every_row_of_the_fixed_point(page, watch, ui):
    fps = api(ui, "GET", "/fixed-points?job_id=1")
    fp = next(f for f in fps if (f["xdot"], f["y"]) == (4.0, 1.4))
    rows = api(ui, "GET", f"/samples?job_id=1&fixed_point_id={fp['id']}&limit=1")
    infeasible = api(ui, "GET", f"/samples?job_id=1&fixed_point_id={fp['id']}&feasible=false&limit=1")
    page.goto(f"/ui/jobs/1?fixed_point_id={fp['id']}")
    page.wait_for_selector("#scatter .main-svg")
    drawn = page.evaluate("""() => document.getElementById('scatter').data.filter(t => t.meta === 'rows')
                                     .map(t => [t.name, t.x.length])""")
    assert sum(n for _, n in drawn) == rows["total"] == 105
    assert sum(n for name, n in drawn if name.startswith("infeasible")) == infeasible["total"] > 0
    # the outcomes by status add up to the job's 735 rows, 67 of them infeasible (the paper's table)
    cells = page.eval_on_selector_all("#outcomes tbody tr", "rows => rows.map(r => [r.cells[1].innerText, +r.cells[2].innerText])")
    assert sum(n for _, n in cells) == 735 and sum(n for f, n in cells if f == "no") == 67
    # the rows' link is to this fixed point's CSV, and it has those rows
    href = page.get_attribute("a[href*='samples.csv?fixed_point_id']", "href")
    csv = httpx.get(ui[0] + href, timeout=30).text.strip().splitlines()
    assert len(csv) == 1 + rows["total"]


def test_the_table_pages_count_and_first_page_agree_with_get_samples(page, watch, ui):
    for query in ("job_id=1", "job_id=1&order=mcot&feasible=true", "feasible=false&order=-solve_time"):
        truth = api(ui, "GET", f"/samples?{query}&limit=50")
        page.goto(f"/ui/table?{query}&limit=50")
        assert int(page.get_attribute("#row-count", "data-total")) == truth["total"]
        ids = page.eval_on_selector_all("#samples-table tbody tr[data-id]", "rows => rows.map(r => +r.dataset.id)")
        assert ids == [r["id"] for r in truth["items"]]
    # best rows: ascending MCOT; the jump goes to the page asked for
    page.goto("/ui/table?order=mcot&feasible=true&limit=20")
    page.fill("#jump-form [name=page]", "3")
    page.press("#jump-form [name=page]", "Enter")  # by keyboard
    page.wait_for_url(re.compile(r"offset=40"))
    third = api(ui, "GET", "/samples?order=mcot&feasible=true&limit=20&offset=40")
    ids = page.eval_on_selector_all("#samples-table tbody tr[data-id]", "rows => rows.map(r => +r.dataset.id)")
    assert ids == [r["id"] for r in third["items"]]
    mcots = [r["step_mcot"] for r in third["items"]]
    assert mcots == sorted(mcots)


def test_the_pages_fit_a_narrow_window(page, watch, ui):
    page.set_viewport_size({"width": 420, "height": 800})
    for path in ("/ui/jobs", "/ui/plan", "/ui/table", "/ui/policies"):
        page.goto(path)
        page.wait_for_load_state("networkidle")
        # the body does not scroll sideways (wide tables scroll inside their own box)
        assert page.evaluate("() => document.documentElement.scrollWidth") <= 421, path
