"""The terrain figures' legends (trial defect 13): the plan's does not cover its start marker; the execution's
names the footholds and the goal position it draws."""

import matplotlib

from service.figures import terrain_plan_figure as tpf
from service.planning.planners import PlannerConfig
from service.planning.sampling import online_control_sampler
from service.planning.terrain_planner import build_terrain_planner
from service.planning.termination import Termination
from workers.model import terrain_courses as tc

matplotlib.use("Agg")


def _figures(monkeypatch):
    caught = []
    monkeypatch.setattr(tpf, "png_of", lambda fig, dpi: caught.append(fig) or b"")
    return caught


def test_legends(monkeypatch):
    terrain = tc.stairs(step_height=0.1, direction="up")
    plan = build_terrain_planner(None, PlannerConfig(planner="rrt-goal"), terrain, goal_x=4.0,
                                 controls=online_control_sampler()).plan(
        (0.0, 2.0, 1.7), (3.0, 1.3), seed=0, termination=Termination(max_nodes=100))
    assert plan.found
    figs = _figures(monkeypatch)
    tpf.terrain_plan_figure_png(plan, terrain)
    fig = figs[0]
    fig.canvas.draw()
    ax = fig.axes[0]
    box = ax.get_legend().get_window_extent()
    sx, sy = ax.transData.transform((0.0, 1.7))
    assert not box.contains(sx, sy)  # the start marker is not under the legend
    tpf.terrain_execution_figure_png(plan, terrain, [])
    labels = [t.get_text() for t in figs[1].axes[0].get_legend().get_texts()]
    assert any("foothold" in t for t in labels) and any("goal position" in t for t in labels)
