"""Control off flat ground (issue 32): success on stairs, stepping stones and rough ground, per method.

    .venv/bin/python -m bench.terrain [--courses 200] [--processes 2] [--plant reference|fast] [--sigmas 0,0.2]
                                      [--families stairs,stones,rough] [--methods blind,online-foothold,nmpc]
                                      [--state PATH] [--figure docs/figures/terrain.png] [--publish] [--db URL]

Families and levels: stairs (flights up and down, or --stairs-direction up or down; step height 0.05, 0.1, 0.15, 0.2 m; tread 0.5 m), stepping stones
(stones 0.6 m, gap 0.1, 0.2, 0.3, 0.5 m), rough ground (0.25 m segments, sigma 0.02, 0.05, 0.1 m): 20 m courses
of workers.model.terrain_courses.generate, seeds 0..courses-1, each one seeded trial per push sigma (ellipse units,
at every apex) and method, on the plant (the reference path by default: every step re-simulated there). A trial
starts at X = 0 on the run-up at the gait --start and succeeds when an apex at X >= --goal-x has V <= 0.1 towards
the goal gait --goal, relative to the ground it stood on; it fails where a toe trips or misses, a step fails, or the
state leaves the valid states.

Methods, side by side:
- blind: a flat law ignoring the terrain (the paper's method: the policy with --db, else the online law with
  no policy), measuring its apex height above the ground it last stood on;
- online-foothold: the online solve over the admissible touchdown angles, with a one-step preview
  (workers/terrain_control.py);
- nmpc: the two-step nonlinear MPC (workers/nmpc.py), given the same time per decision: --nmpc-budget-ms, by
  default the foothold-aware law's mean decision time on calibration courses (printed);
- plans on the terrain: TODO (no planner on a terrain on this branch; a row says so, no number is made up).

Resumable: every trial's result is a line of --state (JSON); a rerun skips the trials it holds (delete the file
to start over). Targets (issue 32), foothold-aware: stairs 0.1 >= 99 % without pushes and >= 95 % with them,
stones 0.3 >= 95 % without pushes, rough 0.05 >= 99 %. Decision time: median <= 2 ms, p99 <= 20 ms.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from bench._common import machine, markdown_table, open_store, policy, publish

FAMILIES = {
    "stairs": ("stairs", "step_height", (0.05, 0.1, 0.15, 0.2), {"direction": "updown", "tread": 0.5}),
    "stones": ("stones", "gap", (0.1, 0.2, 0.3, 0.5), {"stone": 0.6}),
    "rough": ("rough", "sigma", (0.02, 0.05, 0.1), {"segment": 0.25}),
}
METHODS = ("blind", "online-foothold", "nmpc")
TODO_METHOD = "plans on the terrain"
TARGETS = {("stairs", 0.1, 0.0): 0.99, ("stairs", 0.1, 0.2): 0.95, ("stones", 0.3, 0.0): 0.95, ("rough", 0.05, 0.0): 0.99}
CALIBRATION_SEED = 1_000_000

_proc: dict = {}


def _init(db: str | None) -> None:
    if db:
        open_store(db)
    _proc["policy"] = policy() if db else None


def terrain_of(family: str, level: float, course: int, stairs_direction: str = "updown"):
    from workers.model import terrain_courses

    kind, option, _, fixed = FAMILIES[family]
    if family == "stairs":
        fixed = {**fixed, "direction": stairs_direction}
    return terrain_courses.generate(kind, seed=course, **{option: level, **fixed})


def trial(task) -> dict:
    """One course x sigma x method: the trial's outcome, its decision times, energy and distance."""
    from service.planning.controllers import make_terrain_controller
    from service.planning.execution import Executor, Plant
    from service.planning.result import PlanResult

    family, level, sigma, method, course, cfg = task
    terrain = terrain_of(family, level, course, cfg.get("stairs_direction", "updown"))
    pol = _proc.get("policy")
    name = ("policy" if pol is not None else "online") if method == "blind" else method
    options = {"budget_ms": cfg["nmpc_budget_ms"], "seed": course} if method == "nmpc" else {}
    goal = tuple(cfg["goal"])
    controller = make_terrain_controller(name, pol, goal, terrain, **options)
    empty = PlanResult(found=True, status="found", message="the goal gait held from the start", n_steps=0,
                       tree_size=1, policy_id=None, planner="none", elapsed_ms=0.0, steps=[])
    ex = Executor(controller, empty, (0.0, *cfg["start"]), goal, plant=Plant(cfg["plant"], terrain=terrain),
                  push_sigma=sigma, goal_x=cfg["goal_x"])
    t = ex.trial(0, course)
    return {"key": [family, level, sigma, method, course], "success": t.success,
            "failure": t.failure or ("pushed out" if t.reason.startswith("pushed") else None), "steps": t.steps,
            "ms": [round(r.solve_ms, 4) for r in t.records], "energy": t.energy, "distance": t.distance,
            "modes": [r.law_mode for r in t.records if getattr(r, "law_mode", None)]}


def calibrate(cfg: dict, n: int = 3) -> float:
    """The foothold-aware law's mean decision time (ms) on n courses of stairs 0.1, stones 0.3 and rough 0.05,
    no pushes, the fast plant: the NMPC's budget per decision."""
    ms = []
    for family, level in (("stairs", 0.1), ("stones", 0.3), ("rough", 0.05)):
        for c in range(n):
            ms += trial((family, level, 0.0, "online-foothold", CALIBRATION_SEED + c, {**cfg, "plant": "fast"}))["ms"]
    ms = ms[1:]  # the first decision compiles and finds theta*
    return float(np.mean(ms)) if ms else 2.0


def load_state(path: Path) -> tuple[dict | None, dict]:
    """(the run's settings, results by key) from a state file."""
    meta, done = None, {}
    if path.exists():
        for line in path.read_text().splitlines():
            if not line.strip():
                continue
            row = json.loads(line)
            if "meta" in row:
                meta = row["meta"]
            else:
                done[tuple(row["key"])] = row
    return meta, done


def _rate(rows) -> str:
    return f"{100 * sum(r['success'] for r in rows) / len(rows):.1f} %" if rows else "-"


def report(results: dict, families, sigmas, methods, courses: int, cfg: dict) -> str:
    out = [f"machine: {machine()}\n",
           f"## {courses} courses per family and level, 20 m each; start {tuple(cfg['start'])}, goal gait "
           f"{tuple(cfg['goal'])} beyond X = {cfg['goal_x']:g} m; stairs {cfg.get('stairs_direction', 'updown')}; "
           f"{cfg['plant']} plant; NMPC budget "
           f"{cfg['nmpc_budget_ms']:.2f} ms a decision\n"]
    by = {}
    for r in results.values():
        f, lv, s, m, _ = r["key"]
        by.setdefault((f, float(lv), float(s), m), []).append(r)
    rows = []
    for f in families:
        _, option, levels, _ = FAMILIES[f]
        for lv in levels:
            for s in sigmas:
                cells = [f, f"{option} {lv:g}", f"{s:g}"]
                for m in methods:
                    cells.append(_rate(by.get((f, lv, s, m), [])))
                cells.append("TODO")
                target = TARGETS.get((f, lv, s))
                cells.append(f">= {100 * target:.0f} %" if target else "")
                rows.append(cells)
    out.append("### Success (the goal gait beyond the goal position)\n")
    out.append(markdown_table(["family", "level", "push sigma", *methods, TODO_METHOD, "target (foothold-aware)"],
                              rows))
    out.append(f"\n{TODO_METHOD}: TODO, not run: planning on a terrain is another branch's (issue 32's planning "
               "part); this bench gets its row when plans carry a terrain.\n")
    out.append("### Failures, time per apex decision, energy per metre\n")
    rows = []
    for m in methods:
        mine = [r for r in results.values() if r["key"][3] == m]
        if not mine:
            continue
        ms = [x for r in mine for x in r["ms"]]
        fails: dict = {}
        for r in mine:
            if r["failure"]:
                fails[r["failure"]] = fails.get(r["failure"], 0) + 1
        epm = [r["energy"] / r["distance"] for r in mine if r["success"] and r["distance"] > 0]
        modes: dict = {}
        for r in mine:
            for md in r["modes"]:
                modes[md] = modes.get(md, 0) + 1
        rows.append([m, len(mine), ", ".join(f"{k} {v}" for k, v in sorted(fails.items())) or "-",
                     f"{statistics.median(ms):.2f}" if ms else "-",
                     f"{np.percentile(ms, 99):.2f}" if ms else "-",
                     f"{statistics.median(epm):.0f}" if epm else "-",
                     ", ".join(f"{k} {v}" for k, v in sorted(modes.items())) or "-"])
    out.append(markdown_table(["method", "trials", "failures", "decision ms p50", "p99", "J/m (median, successes)",
                               "how it chose (steps)"], rows))
    return "\n".join(out)


def figure(path: str, results: dict, families, sigmas, methods) -> None:
    """Success against difficulty, a panel per family, one line per method and push sigma (a colour per method;
    solid without pushes, dashed with)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(families), figsize=(4.2 * len(families), 3.8), squeeze=False)
    for ax, f in zip(axes[0], families):
        _, option, levels, _ = FAMILIES[f]
        for i, (m, marker) in enumerate(zip(methods, "osD^")):
            for s, ls in zip(sigmas, ("-", "--", ":")):
                ys = []
                for lv in levels:
                    rows = [r for r in results.values() if r["key"][:4] == [f, lv, s, m]]
                    ys.append(100 * sum(r["success"] for r in rows) / len(rows) if rows else np.nan)
                ax.plot(levels, ys, marker=marker, ls=ls, color=f"C{i}", label=f"{m}, sigma {s:g}")
        ax.set_title(f)
        ax.set_xlabel(f"{option} (m)")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("success (%)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--courses", type=int, default=200)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--plant", choices=("reference", "fast"), default="reference")
    ap.add_argument("--sigmas", default="0,0.2")
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--start", default="2.0,1.3", help="the start gait (xdot, y) at X = 0")
    ap.add_argument("--goal", default="2.0,1.3", help="the goal gait (xdot, y)")
    ap.add_argument("--goal-x", type=float, default=20.0)
    ap.add_argument("--stairs-direction", choices=("updown", "up", "down"), default="updown",
                    help="the stairs' flights (up and down ignore the course's seed: only the pushes differ)")
    ap.add_argument("--nmpc-budget-ms", type=float, help="default: the foothold-aware law's mean, calibrated")
    ap.add_argument("--state", default="terrain-bench.jsonl", help="the resumable results file")
    ap.add_argument("--figure", help="success against difficulty (PNG), e.g. docs/figures/terrain.png")
    ap.add_argument("--publish", action="store_true", help="write the output into docs/results/terrain.md")
    ap.add_argument("--db", help="a store holding a policy: the blind law is then the policy, and the online "
                    "laws start from it")
    args = ap.parse_args()
    families = [f for f in args.families.split(",") if f]
    methods = [m for m in args.methods.split(",") if m]
    sigmas = [float(s) for s in args.sigmas.split(",") if s]
    state = Path(args.state)
    meta, done = load_state(state)
    cfg = {"plant": args.plant, "start": [float(v) for v in args.start.split(",")],
           "goal": [float(v) for v in args.goal.split(",")], "goal_x": args.goal_x, "db": bool(args.db),
           "stairs_direction": args.stairs_direction}
    if meta is not None:
        if {k: meta[k] for k in cfg} != cfg:
            raise SystemExit(f"{state} holds a run with other settings ({meta}): delete it or pass them")
        cfg = meta
    else:
        _init(args.db)
        cfg["nmpc_budget_ms"] = args.nmpc_budget_ms if args.nmpc_budget_ms is not None else calibrate(cfg)
        state.write_text(json.dumps({"meta": cfg}) + "\n")
    print(f"NMPC budget {cfg['nmpc_budget_ms']:.2f} ms a decision; {len(done)} trials already in {state}",
          flush=True)
    tasks = [(f, lv, s, m, c, cfg) for f in families for lv in FAMILIES[f][2] for s in sigmas for m in methods
             for c in range(args.courses) if (f, lv, s, m, c) not in done]
    t0 = time.perf_counter()
    with Pool(args.processes, initializer=_init, initargs=(args.db,)) as pool, state.open("a") as fh:
        for n, row in enumerate(pool.imap_unordered(trial, tasks, chunksize=1), start=1):
            fh.write(json.dumps(row) + "\n")
            fh.flush()
            done[tuple(row["key"])] = row
            if n % 20 == 0 or n == len(tasks):
                el = time.perf_counter() - t0
                print(f"{n}/{len(tasks)} trials, {el:.0f} s, about {el / n * (len(tasks) - n):.0f} s to go",
                      flush=True)
    keep = {k: r for k, r in done.items() if k[0] in families and k[3] in methods and float(k[2]) in sigmas
            and k[4] < args.courses}
    text = report(keep, families, sigmas, methods, args.courses, cfg)
    if args.figure:
        figure(args.figure, keep, families, sigmas, methods)
    if args.publish:
        publish(text, "docs/results/terrain.md", "Control on terrain")
    else:
        print(text)


if __name__ == "__main__":
    main()
