"""What an anonymous read or plan costs the server (issue 20): drawing an animation and a large plan's
figure, and the bytes a plan stores with and without its tree.

    .venv/bin/python -m bench.resources --db URL   (a store with a trained policy)

Animation: one trial of a fast-plant execution of an rrt-robust plan, the GIF of 41 frames (its first
steps) and of the whole trial (target: the 41-frame GIF <= 1 s; it took 4.6 s when the trail was
redrawn per frame and every frame was a matplotlib figure). Figure: a plan grown to 10,000 nodes
(1.27 s before). Stored bytes: the plans row's result, as JSON. Medians of 5.
"""

from __future__ import annotations

import argparse
import json

from bench._common import machine, markdown_table, median_time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True)
    args = ap.parse_args()
    from io import BytesIO

    from PIL import Image

    from db.store import Store
    from service.figures.execution_figure import animation_gif
    from service.figures.plan_figure import plan_figure_png
    from service.planning.planners import PlannerConfig, build_planner
    from service.planning.termination import Termination
    from service.usecases.executions import ExecutionRequest, executor_for
    from workers.policy import load_policy

    policy = load_policy(Store(args.db))
    # the planner itself, not the plan use case: these plans are drawn, not added to the store's plan log, and the
    # 10,000-node one grows all its nodes, not what a request's time budget allows
    config = PlannerConfig(planner="rrt-robust")
    plan = build_planner(policy, config).plan((2.0, 1.3), (5.0, 1.3), seed=1)
    req = ExecutionRequest(controller="policy", plant="fast", push_sigma=0.1)
    trial = executor_for(policy, config, {"start": (2.0, 1.3), "goal": (5.0, 1.3)}, plan, req).run(1)[1][0]
    rows = []
    for name, t in (("first steps", trial.model_copy(update={"records": trial.records[:3]})), ("whole trial", trial)):
        gif = animation_gif(t, (2.0, 1.3))
        frames = Image.open(BytesIO(gif)).n_frames
        rows.append((f"animation.gif, {name}", f"{frames} frames", f"{median_time(lambda: animation_gif(t, (2.0, 1.3)), repeat=5):.3f} s",
                     f"{len(gif) / 1024:.0f} KiB"))
    big = build_planner(policy, PlannerConfig(planner="rrt")).plan(
        (2.0, 1.3), (6.5, 1.9), seed=0, termination=Termination(max_nodes=10_000, max_iterations=10_000_000))
    rows.append(("figure.png, a 10,000-node plan", f"{big.tree_size} nodes",
                 f"{median_time(lambda: plan_figure_png(big), repeat=5):.3f} s", "-"))
    without = len(json.dumps(big.model_dump(mode="json", exclude={"tree"})))
    with_tree = len(json.dumps(big.model_dump(mode="json")))
    capped = len(json.dumps({**big.model_dump(mode="json"), "tree": [n.model_dump(mode="json") for n in big.tree[:2000]]}))
    print(f"machine: {machine()}\n")
    print(markdown_table(("what", "size", "median time", "bytes"), rows))
    print()
    print(markdown_table(("a 10,000-node plan's stored result", "bytes"),
                         [("without its tree (the default)", f"{without:,}"), ("with its tree capped at 2000 nodes "
                          "(include_tree)", f"{capped:,}"), ("with its whole tree (before: every plan)", f"{with_tree:,}")]))


if __name__ == "__main__":
    main()
