"""Control off flat ground (issue 32): success on stairs, stepping stones and rough ground, per method.

    .venv/bin/python -m bench.terrain [--courses 200] [--processes 2] [--plant reference|fast] [--sigmas 0,0.2]
                                      [--families stairs,stones,rough] [--methods blind,plan-feedback,...]
                                      [--planner rrt-goal] [--plan-nodes 1000] [--state PATH]
                                      [--cells all|targets] [--figure docs/figures/terrain.png] [--publish] [--db URL]

Families and levels: stairs (flights up and down, or --stairs-direction up or down; step height 0.05, 0.1, 0.15,
0.2 m; tread 0.5 m), stepping stones (stones 0.6 m, gap 0.1, 0.2, 0.3, 0.5 m), rough ground (0.25 m segments,
sigma 0.02, 0.05, 0.1 m): 20 m courses of workers.model.terrain_courses.generate, seeds 0..courses-1, each one
seeded trial per push sigma (ellipse units, at every apex) and method, on the plant (the reference path by default:
every step re-simulated there). A trial starts at X = 0 on the run-up at the gait --start and succeeds when an apex
at X >= --goal-x has V <= 0.1 towards the goal gait --goal, relative to the ground it stood on; it fails where a
toe trips or misses, a step fails, or the state leaves the valid states (at most 200 steps).

Methods, side by side:
- blind: a flat law ignoring the terrain (the paper's method: the policy with --db, else the online law with
  no policy), measuring its apex height above the ground it last stood on;
- plan-feedback: the course's plan on the terrain (below), its fixed points followed with the blind method's law
  (the policy, else the online law) choosing its control at the apex over the foothold that control lands on
  (as the plan chose it): what executing a terrain plan with `policy` does;
- online-foothold: the online solve over the admissible touchdown angles, with a one-step preview
  (workers/terrain_control.py), steering to the goal gait from the start;
- plan-foothold: the course's plan, its fixed points followed with online-foothold;
- nmpc: the two-step nonlinear MPC (workers/nmpc.py), given the same time per decision: --nmpc-budget-ms, by
  default the foothold-aware law's mean decision time on calibration courses (printed);
- plan-nmpc: the course's plan, its fixed points followed with nmpc (its budget the same).

A course's plan (bench/terrain_plans.py) is made once for the plan methods and every push sigma: --planner
(rrt-goal) on the course from (0, --start) to --goal beyond --goal-x, seeded with the course's seed, at most
--plan-nodes tree nodes (1,000; no clock: the same plan under any load); its controls the policy's (--db), else
the online law's. A course without a plan in the budget is a failure of every plan method ("no plan"). The
planner's time is reported per plan, apart from the time per apex decision.

Energy per metre: a trial's mechanical energy (the paper's Eq. 8 numerator, summed over its steps: the integral
of |spring power| plus |actuator power| over each stance, the plant's own) over the distance it travelled (X at the
last apex minus X at the start); the median over the method's successful trials.

Resumable: every trial's result and every plan is a line of --state (JSON); a rerun skips what it holds (delete
the file to start over); --report-only reports what it holds and runs nothing. Targets (issue 32), foothold-aware:
stairs 0.1 >= 99 % without pushes and >= 95 % with them, stones 0.3 >= 95 % without pushes, rough 0.05 >= 99 %
(marked in the table for online-foothold and plan-foothold). Decision time: median <= 2 ms, p99 <= 20 ms.
"""

from __future__ import annotations

import argparse
import json
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from bench._common import open_store, policy, publish
from bench.terrain_plans import (DEFAULT_PLAN_NODES, DEFAULT_PLANNER, NO_PLAN, PLAN_METHODS, controller_name,
                                 followed, plan_course, plan_key)
from bench.terrain_report import FAMILIES, TARGETS, figure, report

METHODS = ("blind", "plan-feedback", "online-foothold", "plan-foothold", "nmpc", "plan-nmpc")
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


def plan_task(task) -> dict:
    """One course's plan (family, level, course, cfg): its state row (bench/terrain_plans.py)."""
    family, level, course, cfg = task
    terrain = terrain_of(family, level, course, cfg.get("stairs_direction", "updown"))
    return plan_course(terrain, _proc.get("policy"), plan_key(family, level, course), cfg)


def trial(task) -> dict:
    """One course x sigma x method (a plan method: with the course's plan row): the trial's outcome, its decision
    times, energy, distance and wall time."""
    from service.planning.controllers import make_terrain_controller
    from service.planning.execution import Executor, Plant
    from service.planning.result import PlanResult

    family, level, sigma, method, course, cfg, *planned = task
    key = [family, level, sigma, method, course]
    t0 = time.perf_counter()
    pol = _proc.get("policy")
    plan = None
    if method in PLAN_METHODS:
        plan = followed(planned[0] if planned else None)
        if plan is None:
            return {"key": key, "success": False, "failure": NO_PLAN, "steps": 0, "ms": [], "energy": 0.0,
                    "distance": 0.0, "modes": [], "wall_s": 0.0}
        name = controller_name(method, pol)
    else:
        name = ("policy" if pol is not None else "online") if method == "blind" else method
        plan = PlanResult(found=True, status="found", message="the goal gait held from the start", n_steps=0,
                          tree_size=1, policy_id=None, planner="none", elapsed_ms=0.0, steps=[])
    terrain = terrain_of(family, level, course, cfg.get("stairs_direction", "updown"))
    options = {"budget_ms": cfg["nmpc_budget_ms"], "seed": course} if name == "nmpc" else {}
    goal = tuple(cfg["goal"])
    controller = make_terrain_controller(name, pol, goal, terrain, blind=method == "blind", **options)
    ex = Executor(controller, plan, (0.0, *cfg["start"]), goal, plant=Plant(cfg["plant"], terrain=terrain),
                  push_sigma=sigma, goal_x=cfg["goal_x"])
    t = ex.trial(0, course)
    return {"key": key, "success": t.success,
            "failure": t.failure, "steps": t.steps,
            "ms": [round(r.solve_ms, 4) for r in t.records], "energy": t.energy, "distance": t.distance,
            "modes": [r.law_mode for r in t.records if getattr(r, "law_mode", None)],
            "wall_s": round(time.perf_counter() - t0, 3)}


def calibrate(cfg: dict, n: int = 3) -> float:
    """The foothold-aware law's mean decision time (ms) on n courses of stairs 0.1, stones 0.3 and rough 0.05,
    no pushes, the fast plant: the NMPC's budget per decision."""
    ms = []
    for family, level in (("stairs", 0.1), ("stones", 0.3), ("rough", 0.05)):
        for c in range(n):
            ms += trial((family, level, 0.0, "online-foothold", CALIBRATION_SEED + c, {**cfg, "plant": "fast"}))["ms"]
    ms = ms[1:]  # the first decision compiles and finds theta*
    return float(np.mean(ms)) if ms else 2.0


def load_state(path: Path) -> tuple[dict | None, dict, dict]:
    """(the run's settings, trial results by key, plans by course) from a state file (its last settings line
    holds)."""
    meta, done, plans = None, {}, {}
    if path.exists():
        for line in path.read_text().splitlines():
            if not line.strip():
                continue
            row = json.loads(line)
            if "meta" in row:
                meta = row["meta"]
            elif "plan" in row:
                plans[plan_key(*row["plan"])] = row
            else:
                done[tuple(row["key"])] = row
    return meta, done, plans


class _InProcess:
    """--processes 1: the tasks in this process, in order (no fork). A forked pool worker of a process with other
    threads (a pytest worker's Ray and asyncio threads) can start with a lock another thread held, and wait on it for
    ever: tests/bench/test_terrain.py hung so in CI, its pool's terminate waiting on that worker."""

    def __init__(self, db):
        _init(db)

    def imap_unordered(self, fn, tasks, chunksize=1):
        return map(fn, tasks)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _pool(processes: int, db):
    return _InProcess(db) if processes <= 1 else Pool(processes, initializer=_init, initargs=(db,))


def _run(pool, fn, tasks, fh, what: str):
    """Each task's row through the pool, appended to the state file as it comes."""
    t0 = time.perf_counter()
    for n, row in enumerate(pool.imap_unordered(fn, tasks, chunksize=1), start=1):
        fh.write(json.dumps(row) + "\n")
        fh.flush()
        yield row
        if n % 20 == 0 or n == len(tasks):
            el = time.perf_counter() - t0
            print(f"{n}/{len(tasks)} {what}, {el:.0f} s, about {el / n * (len(tasks) - n):.0f} s to go", flush=True)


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
    ap.add_argument("--cells", choices=("all", "targets"), default="all",
                    help="targets: only the issue's target cells (family, level, push sigma; terrain_report.TARGETS), "
                         "e.g. to run those on more courses than the rest")
    ap.add_argument("--nmpc-budget-ms", type=float, help="default: the foothold-aware law's mean, calibrated")
    ap.add_argument("--state", default="terrain-bench.jsonl", help="the resumable results file")
    ap.add_argument("--figure", help="success against difficulty (PNG), e.g. docs/figures/terrain.png")
    ap.add_argument("--publish", action="store_true", help="write the output into docs/results/terrain.md")
    ap.add_argument("--db", help="a store holding a policy: the blind law and the plans' controls are then the "
                    "policy's, and the online laws start from it")
    ap.add_argument("--planner", default=DEFAULT_PLANNER, help="the terrain planner of the plan methods")
    ap.add_argument("--plan-nodes", type=int, default=DEFAULT_PLAN_NODES, help="a plan's budget (tree nodes)")
    ap.add_argument("--report-only", action="store_true", help="plan and run nothing: the report (and --figure, "
                    "--publish) of what --state holds, each cell saying how many of its courses it has")
    args = ap.parse_args()
    families = [f for f in args.families.split(",") if f]
    methods = [m for m in args.methods.split(",") if m]
    unknown = [m for m in methods if m not in METHODS] + [f for f in families if f not in FAMILIES]
    if unknown:
        raise SystemExit(f"unknown method or family {', '.join(unknown)}: the methods are {', '.join(METHODS)}, "
                         f"the families {', '.join(FAMILIES)}")
    sigmas = [float(s) for s in args.sigmas.split(",") if s]
    state = Path(args.state)
    meta, done, plans = load_state(state)
    cfg = {"plant": args.plant, "start": [float(v) for v in args.start.split(",")],
           "goal": [float(v) for v in args.goal.split(",")], "goal_x": args.goal_x, "db": bool(args.db),
           "stairs_direction": args.stairs_direction, "planner": args.planner, "plan_nodes": args.plan_nodes}
    if meta is not None:
        # a state file from before the plan methods has no plan settings: it takes these
        if {k: meta[k] for k in cfg if k in meta} != {k: cfg[k] for k in cfg if k in meta}:
            raise SystemExit(f"{state} holds a run with other settings ({meta}): delete it or pass them")
        if any(k not in meta for k in cfg):
            meta = {**cfg, **meta}
            with state.open("a") as fh:
                fh.write(json.dumps({"meta": meta}) + "\n")
        cfg = meta
    else:
        _init(args.db)
        cfg["nmpc_budget_ms"] = args.nmpc_budget_ms if args.nmpc_budget_ms is not None else calibrate(cfg)
        state.write_text(json.dumps({"meta": cfg}) + "\n")
    print(f"NMPC budget {cfg['nmpc_budget_ms']:.2f} ms a decision; {len(done)} trials and {len(plans)} plans "
          f"already in {state}", flush=True)
    wanted = (lambda f, lv, s: True) if args.cells == "all" else (lambda f, lv, s: (f, lv, s) in TARGETS)
    grid = [(f, lv, c) for f in families for lv in FAMILIES[f][2] for c in range(args.courses)
            if any(wanted(f, lv, s) for s in sigmas)]
    to_plan = [(f, lv, c, cfg) for f, lv, c in grid if any(m in PLAN_METHODS for m in methods)
               and plan_key(f, lv, c) not in plans]
    if args.report_only:
        to_plan, grid = [], []
    with _pool(args.processes, args.db) as pool, state.open("a") as fh:
        for row in _run(pool, plan_task, to_plan, fh, "plans"):
            plans[plan_key(*row["plan"])] = row
        tasks = [(f, lv, s, m, c, cfg, *([plans[plan_key(f, lv, c)]] if m in PLAN_METHODS else []))
                 for f, lv, c in grid for s in sigmas for m in methods if (f, lv, s, m, c) not in done
                 and wanted(f, lv, s)]
        for row in _run(pool, trial, tasks, fh, "trials"):
            done[tuple(row["key"])] = row
    keep = {k: r for k, r in done.items() if k[0] in families and k[3] in methods and float(k[2]) in sigmas
            and k[4] < args.courses}
    text = report(keep, plans, families, sigmas, methods, args.courses, cfg)
    if args.figure:
        figure(args.figure, keep, families, sigmas, methods)
    if args.publish:
        publish(text, "docs/results/terrain.md", "Control on terrain")
    else:
        print(text)


if __name__ == "__main__":
    main()
