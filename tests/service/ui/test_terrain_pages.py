"""A plan on a terrain in Chromium (issue 32): its plan page executes it on its terrain from the form (the terrain
laws offered first, online-foothold chosen), shows the execution's success rate as the REST API stores it, its
trials over the terrain and the GIF; the execution's page draws them too (no funnel plane: that is for flat plans),
with no console error and nothing from another origin."""

from __future__ import annotations

import os
import re
from pathlib import Path

from tests.service.ui.test_pages import api

FORM = "#execute-form"


def loaded(page, selector: str) -> int:
    """The natural width of the image at `selector` once the browser has it (0: it did not decode)."""
    page.wait_for_function("(s) => document.querySelector(s).complete && document.querySelector(s).src", arg=selector,
                           timeout=60_000)
    return page.evaluate("(s) => document.querySelector(s).naturalWidth", selector)


def screenshot(page, name: str) -> None:
    """`make screenshots`: docs/usage/dashboard.md's pictures of a terrain plan, from this test."""
    if os.environ.get("HOPPER_SCREENSHOTS"):
        out = Path(os.environ["HOPPER_SCREENSHOTS"])
        out.mkdir(parents=True, exist_ok=True)
        page.wait_for_load_state("networkidle")
        page.screenshot(path=out / name, full_page=True)


def test_a_terrain_plan_is_executed_from_its_page_and_drawn_over_its_terrain(page, watch, ui):
    plan = api(ui, "POST", "/plan", json={"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": "stairs",
                                          "goal_x": 5.0, "seed": 1})
    assert plan["found"], plan
    page.goto(f"/ui/plan?plan_id={plan['id']}")
    page.wait_for_selector(f"{FORM}:not([hidden])")
    assert "on its terrain" in page.inner_text(f"{FORM} h2")
    # trial defect 5: no flat (xdot, y) plane, plan form with the defaults nor empty download buttons
    for flat_only in ("#plane", "#plan-form", "#controls-plot", "#trials-plot"):
        assert page.query_selector(flat_only) is None, flat_only
    assert page.inner_text("h1") == f"Plan {plan['id']} on its terrain"
    offered = page.eval_on_selector_all(f"{FORM} [name=controller] option", "os => os.map((o) => o.value)")
    assert offered[:2] == ["online-foothold", "nmpc"] and "policy" in offered
    assert page.input_value(f"{FORM} [name=controller]") == "online-foothold"
    page.fill(f"{FORM} [name=trials]", "2")
    page.fill(f"{FORM} [name=push_sigma]", "0")
    page.select_option(f"{FORM} [name=plant]", "fast")
    page.click(f"{FORM} button[type=submit]")
    page.wait_for_function("() => document.querySelector('#execution-outcome').textContent.includes('success rate')",
                           timeout=60_000)
    text = page.inner_text("#execution-outcome")
    ex_id = int(re.match(r"Execution (\d+)", text).group(1))
    ex = api(ui, "GET", f"/executions/{ex_id}?include_trials=false")
    assert ex["plan_id"] == plan["id"] and ex["terrain_id"] == plan["terrain_id"]
    assert ex["controller"] == "online-foothold" and ex["summary"]["trials"] == 2 and ex["parameters"]["plant"] == "fast"
    assert f"success rate {100 * ex['summary']['success_rate']:.1f} %" in text
    assert loaded(page, "#execution-figure") == 1500  # the terrain execution figure (15 in at 100 dpi), not a plane
    assert loaded(page, "#animation") == 640
    assert page.get_attribute("#execution-link", "href") == f"/ui/executions/{ex_id}"
    screenshot(page, "terrain-plan.png")
    page.click("#execution-link")
    page.wait_for_url(f"**/ui/executions/{ex_id}")
    assert loaded(page, ".terrain-figure") == 1500
    assert loaded(page, ".terrain-animation") == 640
    assert page.query_selector(".plot") is None  # the funnel plane and V plot are the flat executions'
    screenshot(page, "terrain-execution.png")
    page.wait_for_load_state("networkidle")
