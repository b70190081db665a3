"""Optimal plans: SST beside rrt-goal, rrt-robust and OMPL's own control planners (issue 18).

    .venv/bin/python -m bench.optimal --db sqlite:///bench/.work/dense.db [--seeds 10] [--budget-ms 2000]
                                      [--trials 50] [--processes 2] [--figure docs/figures/anytime.png]

(`python -m bench.plan --optimal ...` runs the same.) The paper's four scenarios and four more across the box,
--seeds seeds each. Per plan: steps, energy (Sigma MCOT m g distance) and the energy re-computed on the
reference path (every plan re-simulated there). The OMPL peer (pip `ompl`, an optional bench dependency:
`pip install ompl==2.0.1`): control::KPIECE1 and control::RRT over the project's fast propagator, one apex
step per propagation, uniform random controls in the solver's bounds, the goal V <= 0.1 (a ball of radius
sqrt(0.1) in the metric (xdot / s1, y / s2), the space they plan in), the same time budget. Then the anytime
cost of SST after 0.1, 0.5 and 2 s, and every plan of the paper's scenarios executed under pushes
(sigma 0.3, --trials trials, feedback on the reference plant; OMPL's plans replayed open loop, having no
funnels to feed back into).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from multiprocessing import Pool

from bench._common import machine, markdown_table, open_store, policy
from bench.optimal_report import cost_at

#: The paper's four scenarios, then four across the box (long, back, mostly in height, from the slow corner).
SCENARIOS = (((2.0, 1.3), (5.0, 1.3)), ((5.0, 1.3), (2.0, 1.3)), ((2.0, 1.3), (4.0, 1.6)), ((5.0, 1.3), (2.0, 1.6)),
             ((1.0, 1.5), (6.0, 1.7)), ((6.0, 1.7), (1.0, 1.5)), ((3.0, 1.8), (3.5, 1.2)), ((0.5, 1.3), (3.5, 1.9)))
PAPER = 4
#: label -> (planner, objective, margin)
PLANNERS = {"rrt-goal": ("rrt-goal", None, False), "rrt-robust": ("rrt-robust", None, False),
            "sst (energy)": ("sst", "energy", False), "sst (steps)": ("sst", "steps", False),
            "sst (energy, margin)": ("sst", "energy", True), "sst (steps, margin)": ("sst", "steps", True)}
OMPL_PLANNERS = ("KPIECE1", "RRT")
CHECKPOINTS_MS = (100.0, 500.0, 2000.0)


def reference_energy(start, controls) -> tuple[float, float, tuple[float, float] | None]:
    """(energy J, distance m, final state or None) of the controls replayed from start on the reference path."""
    from workers.model import make_propagator

    plant = make_propagator("reference")
    x, energy, dist = tuple(start), 0.0, 0.0
    for u in controls:
        step = plant.propagate(x, u)
        if not step.ok:
            return math.nan, math.nan, None
        energy += step.energy
        dist += step.distance
        x = step.next_state
    return energy, dist, x


def plan_task(task):
    """One planner of ours on one scenario and seed: its outcome, verified on the reference path."""
    from service.planning.planners import PlannerConfig, SSTOptions, build_planner
    from service.planning.termination import Termination

    label, (start, goal), seed, budget_ms = task
    planner, objective, margin = PLANNERS[label]
    options = SSTOptions(objective=objective, margin=margin) if planner == "sst" else None
    # the planner itself, not the plan use case: this bench times the planner alone (no store, no gate)
    p = build_planner(policy(), config=PlannerConfig(planner=planner, options=options))
    r = p.plan(start, goal, seed=seed, include_tree=False, termination=Termination(time_budget_ms=budget_ms))
    e_ref, _, end = reference_energy(start, [s.control for s in r.steps]) if r.found else (math.nan, 0, None)
    from workers.model import OrbitalLyapunov

    reached = end is not None and OrbitalLyapunov().at(end, goal) <= 0.1 * (1 + 1e-6)
    history = [(h.elapsed_ms, h.cost, h.energy_j, h.n_steps) for h in (r.cost_history or [])]
    return dict(label=label, scenario=(start, goal), seed=seed, found=r.found, steps=r.n_steps,
                energy=r.energy_j, energy_ref=e_ref, verified=bool(r.found and reached), elapsed_ms=r.elapsed_ms,
                history=history, first_cost=r.first_cost,
                plan=[(s.state, s.fixed_point, s.control) for s in r.steps] if r.found else None)


def ompl_task(task):
    """OMPL's control planner on one scenario and seed (the project's fast propagator, uniform controls)."""
    import os

    from ompl import base as ob
    from ompl import control as oc
    from ompl import util as ou

    from workers.model import OrbitalLyapunov, make_propagator
    from workers.trajopt import Bounds

    name, (start, goal), seed, budget_ms = task
    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # (its seed cannot be set once a process has drawn: runs are not seeded)
    L, prop, B = OrbitalLyapunov(), make_propagator("fast"), Bounds()
    space = ob.RealVectorStateSpace(2)
    b = ob.RealVectorBounds(2)
    b.setLow(0, 0.0)
    b.setHigh(0, 7.0 / L.s1)
    b.setLow(1, 1.0 / L.s2)
    b.setHigh(1, 2.0 / L.s2)
    space.setBounds(b)
    cspace = oc.RealVectorControlSpace(space, 3)
    cb = ob.RealVectorBounds(3)
    for i, (lo, hi) in enumerate((B.theta, B.p_c, B.p_r)):
        cb.setLow(i, float(lo))
        cb.setHigh(i, float(hi))
    cspace.setBounds(cb)
    ss = oc.SimpleSetup(cspace)
    l0 = prop.params.l0

    def valid(state):
        return 0.0 <= state[0] * L.s1 <= 7.0 and l0 < state[1] * L.s2 <= 2.0

    def propagate(s, control, duration, result):
        step = prop.propagate((s[0] * L.s1, s[1] * L.s2), (control[0], control[1], control[2]))
        nxt = step.next_state
        result[0], result[1] = ((nxt[0] / L.s1, nxt[1] / L.s2) if step.ok else (-1.0, -1.0))

    ss.setStateValidityChecker(valid)
    ss.setStatePropagator(propagate)
    si = ss.getSpaceInformation()
    si.setPropagationStepSize(1.0)
    si.setMinMaxControlDuration(1, 1)
    a, g = space.allocState(), space.allocState()
    a[0], a[1] = start[0] / L.s1, start[1] / L.s2
    g[0], g[1] = goal[0] / L.s1, goal[1] / L.s2
    ss.setStartAndGoalStates(a, g, math.sqrt(0.1))
    ss.setPlanner(oc.KPIECE1(si) if name == "KPIECE1" else oc.RRT(si))
    t0 = time.perf_counter()
    ss.solve(budget_ms / 1000.0)
    elapsed = (time.perf_counter() - t0) * 1e3
    found = bool(ss.haveExactSolutionPath())
    controls = []
    if found:
        path = ss.getSolutionPath()
        controls = [tuple(float(path.getControl(i)[j]) for j in range(3)) for i in range(path.getControlCount())]
    e_ref, _, end = reference_energy(start, controls) if found else (math.nan, 0, None)
    reached = end is not None and L.at(end, goal) <= 0.1 * (1 + 1e-6)
    os.environ.setdefault("NB_NO_LEAK_WARNINGS", "1")
    return dict(label=f"OMPL {name}", scenario=(start, goal), seed=seed, found=found, steps=len(controls),
                energy=e_ref, energy_ref=e_ref, verified=bool(found and reached), elapsed_ms=elapsed, history=[],
                first_cost=None, controls=controls)


def execute_task(task):
    """One plan executed under pushes: (label, scenario, successes, trials)."""
    from service.planning.planners import PlannerConfig
    from service.planning.result import PlanResult, PlanStep
    from service.usecases.executions import ExecutionRequest, executor_for

    label, start, goal, seed, steps, sigma, trials, open_loop = task
    plan = PlanResult(found=True, status="found", message="", n_steps=len(steps), tree_size=0, policy_id=None,
                      planner=label, elapsed_ms=0.0, steps=[PlanStep(state=s, fixed_point=fp, control=u, next_state=s,
                                                                     v_next=0.0, v_goal=0.0) for s, fp, u in steps])
    req = ExecutionRequest(controller="open-loop" if open_loop else "policy", plant="reference", push_sigma=sigma)
    _, results = executor_for(policy(), PlannerConfig(), {"start": start, "goal": goal}, plan, req).run(trials,
                                                                                                     seed=seed)
    return label, (start, goal), sum(r.success for r in results), len(results)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True, help="a store with a trained policy")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--budget-ms", type=float, default=2000.0)
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--ompl-trials", type=int, default=30)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--no-ompl", action="store_true")
    ap.add_argument("--figure", help="the anytime figure: cost against time per planner (PNG)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    tasks = [(label, sc, seed, args.budget_ms) for label in PLANNERS for sc in SCENARIOS for seed in range(args.seeds)]
    ompl_ok = not args.no_ompl
    if ompl_ok:
        try:
            import ompl  # noqa: F401
        except ImportError:
            ompl_ok = False
            print("ompl is not installed (pip install ompl==2.0.1): the OMPL rows are left out\n")
    with Pool(args.processes, initializer=open_store, initargs=(args.db,)) as pool:
        rows = pool.map(plan_task, tasks, chunksize=1)
        if ompl_ok:
            rows += pool.map(ompl_task, [(n, sc, seed, args.budget_ms) for n in OMPL_PLANNERS for sc in SCENARIOS
                                          for seed in range(args.seeds)], chunksize=1)
        plan_s = time.perf_counter() - t0
        labels = list(PLANNERS) + ([f"OMPL {n}" for n in OMPL_PLANNERS] if ompl_ok else [])
        by = {(r["label"], r["scenario"]): [] for r in rows}
        for r in rows:
            by[(r["label"], r["scenario"])].append(r)
        # executions under pushes, the paper's scenarios
        ex_tasks = []
        for r in rows:
            if r["found"] and r["scenario"] in SCENARIOS[:PAPER]:
                s, g = r["scenario"]
                if r.get("plan") is not None:
                    ex_tasks.append((r["label"], s, g, r["seed"], r["plan"], 0.3, args.trials, False))
                elif r.get("controls"):
                    from workers.model import make_propagator

                    fast, x, steps = make_propagator("fast"), tuple(s), []
                    for u in r["controls"]:
                        steps.append((x, tuple(g), u))
                        x = fast.propagate(x, u).next_state
                    ex_tasks.append((r["label"] + " (open loop)", s, g, r["seed"], steps, 0.3, args.ompl_trials, True))
        executed = pool.map(execute_task, ex_tasks, chunksize=1)
    total_s = time.perf_counter() - t0

    med = lambda xs: statistics.median(xs) if xs else math.nan  # noqa: E731
    print(f"machine: {machine()}\n")
    print(f"## {len(SCENARIOS)} scenarios x {args.seeds} seeds, {args.budget_ms:g} ms budget (planning {plan_s:.0f} s, "
          f"all {total_s:.0f} s on {args.processes} processes)\n")
    head = ("scenario", *labels)
    for what, key, fmt in (("found / verified on the reference path", None, None),
                           ("median steps", "steps", "{:g}"), ("median energy (kJ)", "energy", "{:.2f}")):
        table = []
        for sc in SCENARIOS:
            cells = []
            for label in labels:
                rs = by.get((label, sc), [])
                if key is None:
                    cells.append(f"{sum(r['found'] for r in rs)} / {sum(r['verified'] for r in rs)}")
                else:
                    vals = [r[key] / (1000.0 if key == "energy" else 1.0) for r in rs if r["found"]]
                    cells.append(fmt.format(med(vals)) if vals else "-")
            table.append((f"{sc[0]} -> {sc[1]}", *cells))
        print(f"### {what}\n")
        print(markdown_table(head, table))
        print()
    # energy re-computed on the reference path
    ours = [r for r in rows if r["found"] and r.get("plan") is not None]
    worst = max(abs(r["energy"] - r["energy_ref"]) / r["energy_ref"] for r in ours)
    print(f"plan energy (fast model) against the reference path's: largest relative difference {100 * worst:.1e} % "
          f"over {len(ours)} plans (target < 1 %)\n")
    # the targets
    checks = []
    for sc in SCENARIOS:
        e_sst = med([r["energy"] for r in by[("sst (energy)", sc)] if r["found"]])
        e_rrt = med([r["energy"] for r in by[("rrt-goal", sc)] if r["found"]])
        checks.append((f"{sc[0]} -> {sc[1]}", f"{e_sst / e_rrt:.3f}", "met" if e_sst <= 0.8 * e_rrt else "NOT met"))
    print("### energy: sst (energy) median / rrt-goal median (target <= 0.8)\n")
    print(markdown_table(("scenario", "ratio", ""), checks))
    print()
    if ompl_ok:
        checks = []
        for sc in SCENARIOS[:PAPER]:
            s_sst = med([r["steps"] for r in by[("sst (steps)", sc)] if r["found"]])
            s_kp = med([r["steps"] for r in by[("OMPL KPIECE1", sc)] if r["found"]])
            checks.append((f"{sc[0]} -> {sc[1]}", f"{s_sst:g}", f"{s_kp:g}",
                           "met" if s_sst <= s_kp + 1.5 else "NOT met"))
        print("### steps: sst (steps) median against OMPL KPIECE1's median + 1.5\n")
        print(markdown_table(("scenario", "sst (steps)", "KPIECE1", ""), checks))
        print()
    # anytime
    table = []
    for label in ("sst (energy)", "sst (energy, margin)", "sst (steps)", "sst (steps, margin)"):
        objective = "steps" if "steps" in label else "energy"
        for t_ms in CHECKPOINTS_MS:
            vals = [cost_at(r["history"], t_ms, objective) for sc in SCENARIOS[:PAPER] for r in by[(label, sc)]]
            got = [v for v in vals if v is not None]
            shown = (f"{med(got) / 1000:.2f} kJ" if objective == "energy" else f"{med(got):g} steps") if got else "-"
            table.append((label, f"{t_ms:g} ms", shown, f"{len(got)} of {len(vals)}"))
    print("### anytime: the median cost of the best plan so far, the paper's four scenarios\n")
    print(markdown_table(("planner", "after", "median cost", "plans found by then"), table))
    print()
    improved = [r for r in ours if r["history"] and len(r["history"]) > 1]
    print(f"sst plans whose returned cost is below their first: {len(improved)} of "
          f"{sum(1 for r in ours if r['history'])}; the returned never above the first: "
          f"{all(r['history'][-1][1] <= r['history'][0][1] for r in ours if r['history'])}\n")
    # executions
    agg: dict = {}
    for label, sc, ok, n in executed:
        a = agg.setdefault(label, [0, 0])
        a[0] += ok
        a[1] += n
    print(f"### executed under pushes, sigma 0.3, reference plant, the paper's four scenarios x {args.seeds} plans "
          f"(feedback, {args.trials} trials each; OMPL's open loop, {args.ompl_trials} each)\n")
    print(markdown_table(("planner", "success at the plan's end", "trials"),
                         [(k, f"{100 * a[0] / a[1]:.1f} %", a[1]) for k, a in agg.items()]))
    if args.figure:
        from bench.optimal_report import anytime_figure

        anytime_figure(args.figure, by, labels, args.budget_ms, SCENARIOS[:PAPER])
        print(f"\nwrote {args.figure}")


if __name__ == "__main__":
    main()
