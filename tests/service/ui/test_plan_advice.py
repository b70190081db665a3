"""The plan page beside an sst plan of least energy: it says the plan was not made for pushes, and its
button plans the same request again with the margin (the stored plans, read over REST, are the truth)."""

from __future__ import annotations

import re

from service.usecases.plans import NOT_FOR_PUSHES
from tests.service.ui.test_pages import api, plan_by_clicking


def _plan_id(text: str) -> int:
    return int(re.match(r"Plan (\d+): ", text).group(1))


def test_an_energy_plan_says_it_is_not_for_pushes_and_plans_again_with_the_margin(page, watch, ui):
    first = _plan_id(plan_by_clicking(page, (2.0, 1.3), (5.0, 1.3), planner="sst"))
    energy = api(ui, "GET", f"/plans/{first}")
    assert energy["found"] and energy["request"]["planner"] == "sst" and not energy["request"]["margin"]
    assert page.is_visible("#plan-advice") and page.inner_text("#plan-advice [data-advice]") == NOT_FOR_PUSHES
    page.click("#plan-advice [data-plan-with-margin]")
    page.wait_for_function("(first) => { const m = /^Plan (\\d+): /.exec(document.querySelector('#plan-outcome')"
                           ".textContent); return m && Number(m[1]) !== first; }", arg=first)
    second = _plan_id(page.inner_text("#plan-outcome"))
    again = api(ui, "GET", f"/plans/{second}")
    assert again["request"]["margin"] is True and again["advice"] is None
    for k in ("start", "goal", "planner", "seed", "max_nodes"):  # the same request otherwise
        assert again["request"][k] == energy["request"][k], k
    assert page.is_hidden("#plan-advice") and page.url.endswith(f"/ui/plan?plan_id={second}")
    # reopened, the energy plan says it again (from its stored request)
    page.goto(f"/ui/plan?plan_id={first}")
    page.wait_for_selector("#plan-outcome[data-status=found]")
    assert page.is_visible("#plan-advice")
