"""`hopper plan`, `hopper scenarios`: planning without a server."""

from __future__ import annotations

from typing import get_args

import click

from service.cli.common import (
    build,
    cli_advice,
    flag_named,
    db_option,
    json_option,
    open_ctx,
    output_option,
    parse_pair,
    policy_option,
    policy_ref,
)
from service.cli.render import echo_budget, echo_json, table, timing, write_bytes
from service.cli.robots import robot_option
from service.cli.terrains import parse_apex, print_terrain_plan, terrain_ref
from service.usecases.errors import Conflict, InvalidRequest, NotFound, WorkFailed
from service.usecases import executions, plans, scenarios
from service.usecases.plans import PlannerName
from workers.model import terrain_courses

PLANNER_NAMES = list(get_args(PlannerName))
PLAN_FLAGS = {"start": "--from", "goal": "--to", "policy_id": "--policy", "time_budget_ms": "--time-budget-ms"}


def print_plan(p: plans.PlanOutcome) -> None:
    s, g = p.request["start"], p.request["goal"]
    energy = f", {p.energy_j / 1000:.2f} kJ over {p.distance_m:.2f} m" if p.energy_j is not None else ""
    table(f"plan {p.id}: ({s[0]:g}, {s[1]:g}) -> ({g[0]:g}, {g[1]:g}): {p.status}, {p.n_steps} steps{energy}, "
          f"tree {p.tree_size}, {timing(p)}, policy {p.policy_id}",
          ("step", "state", "fixed point", "θ", "P_c", "P_r", "next state", "V next", "V goal", "MCOT", "energy J"),
          [(i, "({:.3f}, {:.3f})".format(*st.state),
            "({:.3f}, {:.3f})".format(*st.fixed_point) + ("*" if st.extrapolated else ""),
            f"{st.control[0]:.4f}", f"{st.control[1]:.0f}", f"{st.control[2]:.0f}",
            "({:.3f}, {:.3f})".format(*st.next_state), f"{st.v_next:.4f}", f"{st.v_goal:.4f}",
            f"{st.mcot:.3f}" if st.mcot is not None else "-", f"{st.energy_j:.0f}" if st.energy_j is not None else "-")
           for i, st in enumerate(p.steps, 1)])
    if p.cost_history:
        first, last = p.cost_history[0], p.cost_history[-1]
        unit = " J" if p.objective == "energy" else " steps"
        click.echo(f"sst ({p.objective}): first plan {first.cost:.0f}{unit} at {first.elapsed_ms:.0f} ms, returned "
                   f"{last.cost:.0f}{unit} found at {last.elapsed_ms:.0f} ms ({len(p.cost_history)} improvements)")
    if p.verification is not None:
        v = p.verification
        click.echo(f"reference re-simulation: {'verified' if v.verified else 'NOT verified'}"
                   + (f" (final V to the goal {v.v_goal:.4f}, largest deviation {v.max_deviation:.1e})"
                      if v.v_goal is not None else f" ({v.reason})"))
    if p.extrapolated_steps:
        click.echo(f"{p.extrapolated_steps} of {p.n_steps} steps (fixed point marked *) outside the policy's "
                   "training hull without a verified funnel: the funnel there is extrapolated")
    if not p.found and p.closest:
        c = p.closest
        click.echo(f"{p.message}: closest node ({c.state[0]:.3f}, {c.state[1]:.3f}) at V = {c.v_goal:.3f} "
                   f"from the goal, {c.n_steps} steps")
    echo_budget(p)
    if p.advice:
        click.echo(f"advice: {cli_advice(p.advice)}")


def register(cli: click.Group) -> None:
    @cli.command(short_help='Plan a gait transition without a server.')
    @robot_option
    @click.option("--from", "start", required=True, metavar="XDOT,Y|X,XDOT,Y",
                  help="start apex state: XDOT,Y, or X,XDOT,Y with --terrain")
    @click.option("--to", "goal", required=True, metavar="XDOT,Y", help="goal apex state")
    @click.option("--seed", type=int, help="seed of the random samples (default 0)")
    @click.option("--max-nodes", type=int, help="N_p: nodes the tree may grow (default 1000)")
    @click.option("--planner", type=click.Choice(PLANNER_NAMES), help="default rrt-goal; rrt-robust for plans to execute")
    @click.option("--time-budget-ms", type=float, help="planning time budget (default $HOPPER_PLAN_TIME_BUDGET_MS, 2000)")
    @click.option("--max-step-v", type=float, help="reject steps landing above this V of their own fixed point")
    @click.option("--clearance", type=float, help="ellipse units each apex state keeps from the box and the ground "
                  "(default: rrt-robust 0.9, others 0)")
    @click.option("--objective", type=click.Choice(["energy", "steps"]), help="sst: what the plan minimises "
                  "(default energy)")
    @click.option("--margin", is_flag=True, help="sst: rrt-robust's funnel rules too, for a plan to execute")
    @click.option("--funnels", type=click.Choice(["assumed", "verified"]), help="the funnels composed: assumed "
                  "V <= c (default, the paper) or verified V <= c* of the policy (`hopper validate --funnels`)")
    @click.option("--terrain", metavar="NAME|FILE.json|ID", help="plan on a terrain: a preset's name "
                  f"({', '.join(terrain_courses.PRESETS)}), a file of {{\"segments\": [...]}} (and a \"description\"; no "
                  "other key) or of the bare list of segments, or a stored terrain's id; "
                  "--from is then X,XDOT,Y and the footholds are printed per step")
    @click.option("--goal-x", type=float, help="with --terrain: the goal gait is reached at X >= this (m)")
    @policy_option
    @db_option
    @click.option("--no-verify", is_flag=True, help="skip the re-simulation with the reference path")
    @output_option("--plot", "plot_path", help="draw the plan (PNG), like Fig. 6/7; with --terrain "
                   "over its ground, X against height")
    @json_option
    def plan(robot, start, goal, seed, max_nodes, planner, time_budget_ms, max_step_v, clearance, objective, margin,
             funnels, terrain, goal_x, policy, db_url, no_verify, plot_path, as_json) -> None:
        """Plan a gait transition without a server (the paper's Algorithm 1 on the latest policy)."""
        first = parse_apex(start, "--from") if terrain is not None else parse_pair(start, "--from")
        flags = {**PLAN_FLAGS, "terrain": "--terrain", "goal_x": "--goal-x", "funnels": "--funnels"}
        req = build(plans.plan_request, flags, robot=robot,
                    terrain=terrain_ref(terrain), goal_x=goal_x, start=first, goal=parse_pair(goal, "--to"),
                    seed=seed, max_nodes=max_nodes, planner=planner, time_budget_ms=time_budget_ms,
                    max_step_v=max_step_v, clearance=clearance, objective=objective,
                    margin=margin, funnels=funnels, policy_id=policy_ref(policy), verify=not no_verify,
                    include_tree=bool(plot_path))  # the figure draws the tree: stored only when asked
        ctx = open_ctx(db_url)
        try:
            out = plans.make_plan(ctx, req)
        except (InvalidRequest, NotFound, Conflict) as exc:  # the use case's messages name REST fields: say the flags
            raise type(exc)(flag_named(str(exc), flags)) from None
        if plot_path:
            write_bytes(plot_path, plans.plan_figure(ctx, out.id))
        if as_json:
            return echo_json(out.model_dump(mode="json", exclude={"tree", "request"}))
        print_terrain_plan(out) if terrain is not None else print_plan(out)

    @cli.command(short_help='Execute a plan on a plant against pushes and model error.')
    @click.option("--robot", default=None, metavar="NAME", help="the robot (default: the plan's; when planning first, "
                  "paper)")
    @click.option("--plan", "plan_id", type=int, help="a stored plan's id")
    @click.option("--from", "start", metavar="XDOT,Y", help="or plan first: the start apex state")
    @click.option("--to", "goal", metavar="XDOT,Y", help="... and the goal")
    @click.option("--planner", type=click.Choice(PLANNER_NAMES), default="rrt-robust", show_default=True,
                  help="when planning first: plans to execute leave margin for pushes")
    @click.option("--plan-seed", type=int, help="when planning first (default 0)")
    @click.option("--controller", type=click.Choice(executions.ACCEPTED_CONTROLLER_NAMES),
                  help="default policy (feedback: its old name)")
    @click.option("--trials", type=int, help="seeded trials (default 50, at most 1000)")
    @click.option("--push-sigma", type=float, help="push before every step, in ellipse units (default 0)")
    @click.option("--mass-factor", type=float, help="the plant's mass over the model's (default 1)")
    @click.option("--stiffness-factor", type=float, help="the plant's leg stiffness over the model's (default 1)")
    @click.option("--leg-factor", type=float, help="the plant's leg length over the model's (default 1)")
    @click.option("--hold", type=int, help="steps on the goal's cycle after the plan (default 3)")
    @click.option("--seed", type=int, help="seed of the pushes (default 0)")
    @click.option("--plant", type=click.Choice(["reference", "fast"]), help="default reference (the accurate path)")
    @click.option("--nmpc-budget-ms", type=float, help="with --controller nmpc: its time per decision (ms, default 2, "
                  "0.5 to 100)")
    @policy_option
    @db_option
    @output_option("--plot", "plot_path", help="draw V per step and the trials' states (PNG)")
    @output_option("--animate", "gif_path", help="animate one trial of the hopper (GIF)")
    @click.option("--trial", "trial_index", type=int, default=0, show_default=True, help="the trial --animate shows")
    @json_option
    def execute(robot, plan_id, start, goal, planner, plan_seed, controller, trials, push_sigma, mass_factor, stiffness_factor,
                leg_factor, hold, seed, plant, nmpc_budget_ms, policy, db_url, plot_path, gif_path, trial_index,
                as_json) -> None:
        """Execute a plan on a plant, against pushes and model error: the policy closes the loop at every apex."""
        if (plan_id is None) == (start is None or goal is None):
            raise InvalidRequest("give --plan ID, or --from X,Y --to X,Y to plan first")
        req = build(executions.ExecutionRequest, {"controller_options": "--nmpc-budget-ms"}, robot=robot,
                    controller=controller, trials=trials, push_sigma=push_sigma,
                    mass_factor=mass_factor, stiffness_factor=stiffness_factor, leg_factor=leg_factor, hold=hold,
                    seed=seed, plant=plant,
                    controller_options=None if nmpc_budget_ms is None else {"budget_ms": nmpc_budget_ms})
        if not 0 <= trial_index < req.trials:  # refused before any trial runs or is stored
            raise InvalidRequest(f"--trial {trial_index}: the execution runs {req.trials} trials, "
                                 f"numbered 0 to {req.trials - 1}")
        ctx = open_ctx(db_url)
        if plan_id is None:
            preq = build(plans.plan_request, PLAN_FLAGS, robot=robot, start=parse_pair(start, "--from"),
                         goal=parse_pair(goal, "--to"),
                         planner=planner, seed=plan_seed, policy_id=policy_ref(policy))
            planned = plans.make_plan(ctx, preq)
            if not planned.found:
                raise WorkFailed(f"plan {planned.id} found no path ({planned.status}): nothing to execute"
                                 + (f"; {cli_advice(planned.advice)}" if planned.advice else ""))
            plan_id = planned.id
            click.echo(f"plan {plan_id}: {planned.n_steps} steps ({planned.planner})", err=True)
        ex = executions.execute_plan(ctx, plan_id, req)
        if plot_path:
            write_bytes(plot_path, executions.execution_figure(ctx, ex.id))
        if gif_path:
            write_bytes(gif_path, executions.execution_animation(ctx, ex.id, trial_index), f" (trial {trial_index})")
        if as_json:
            return echo_json(ex)
        s = ex.summary
        table(f"execution {ex.id} of plan {plan_id}: {s.controller}, {s.trials} trials on the {req.plant} plant, "
              f"push sigma {req.push_sigma:g}, m x {req.mass_factor:g}, k x {req.stiffness_factor:g}, "
              f"l0 x {req.leg_factor:g} ({s.elapsed_s:.2f} s)",
              ("success at the plan's end", "after holding", "median steps", "largest V", "replans (mean)",
               "decision ms p50 / p99", "ended early"),
              [(f"{100 * s.success_rate:.1f} %", f"{100 * s.success_after_hold_rate:.1f} %", f"{s.median_steps:g}",
                f"{s.largest_v:.3g}" if s.largest_v is not None else "-", f"{s.mean_replans:.2f}",
                f"{s.solve_ms_median:.2f} / {s.solve_ms_p99:.2f}" if s.solve_ms_median is not None else "-",
                executions.failures_described(s.failures) or "-")])
        if ex.advice:
            click.echo(f"advice: {cli_advice(ex.advice)}")

    @cli.command("scenarios", short_help="Plan the paper's four scenarios of Figs. 6 and 7.")
    @robot_option
    @click.option("--seeds", type=int, help="seeds 0..N-1 per scenario (default 10)")
    @click.option("--planner", "planners", type=click.Choice(PLANNER_NAMES), multiple=True,
                  help="planner(s) to run (default both)")
    @policy_option
    @db_option
    @json_option
    def scenarios_cmd(robot, seeds, planners, policy, db_url, as_json) -> None:
        """The paper's four planning scenarios (Fig. 6, 7): found, verified, steps next to the paper's."""
        req = build(scenarios.ScenariosRequest, {"policy_id": "--policy", "planners": "--planner"}, robot=robot, seeds=seeds,
                    planners=list(planners) or None, policy_id=policy_ref(policy))
        rep = scenarios.run_paper_scenarios(open_ctx(db_url), req)
        if as_json:
            return echo_json({"policy_id": rep.policy_id, "scenarios": rep.rows})
        table(f"the paper's scenarios, seeds 0-{rep.seeds - 1}, N_p = 1000, policy {rep.policy_id} "
              "(verified = re-simulated with the reference path)",
              ("planner", "start", "goal", "found", "verified", "steps: median (range)", "paper's steps", "median ms"),
              [(r.planner, "({:g}, {:g})".format(*r.start), "({:g}, {:g})".format(*r.goal), f"{r.found}/{r.n}",
                f"{r.verified}/{r.n}", f"{r.median_steps:g} ({r.min_steps}-{r.max_steps})"
                if r.median_steps is not None else "-", r.paper_steps, f"{r.median_ms:.1f}") for r in rep.rows])

    @cli.command("benchmark", short_help="Compare planners on scenarios over seeds; store every run.")
    @robot_option
    @click.option("--planner", "planners", type=click.Choice(PLANNER_NAMES), multiple=True,
                  help="planner(s) to compare (default all but sst, which runs its whole time budget)")
    @click.option("--scenario", "scenario_names", multiple=True, metavar="NAME",
                  help="scenario(s) by name, as `hopper benchmark --list` prints them (default the paper's four)")
    @click.option("--seeds", type=int, help="seeds 0..N-1 per planner and scenario (default 5)")
    @click.option("--max-nodes", type=int, help="N_p per run (default 1000)")
    @click.option("--list", "list_scenarios", is_flag=True, help="print the scenarios' names and stop")
    @policy_option
    @db_option
    @json_option
    def benchmark_cmd(robot, planners, scenario_names, seeds, max_nodes, list_scenarios, policy, db_url, as_json) -> None:
        """Planner comparison as OMPL's Planner Arena draws it: every run is a stored plan; the dashboard's
        benchmark page (/ui/benchmark) draws the box plots."""
        from rich.progress import Progress

        from service.usecases import benchmarks

        if list_scenarios:
            for name in benchmarks.SCENARIO_NAMES:
                click.echo(name)
            return
        req = build(benchmarks.BenchmarkRequest, {"policy_id": "--policy", "planners": "--planner",
                                                  "scenarios": "--scenario", "max_nodes": "--max-nodes"},
                    robot=robot, planners=list(planners) or None, scenarios=list(scenario_names) or None, seeds=seeds,
                    max_nodes=max_nodes, policy_id=policy_ref(policy))
        ctx = open_ctx(db_url)
        with Progress(transient=True, disable=as_json) as bar:
            task = bar.add_task("planning", total=req.n_runs())
            rep = benchmarks.run_benchmark(ctx, req, on_run=lambda _r: bar.advance(task))
        if as_json:
            return echo_json(rep)
        table(f"benchmark {rep.id}: {rep.n_runs} runs, policy {rep.policy_id}",
              ("planner", "runs", "failures", "by status", "median steps", "median ms", "median tree size"),
              [(p.planner, p.runs, p.failures, ", ".join(f"{k}: {v}" for k, v in p.by_status.items()),
                f"{p.median_steps:g}" if p.median_steps is not None else "-", f"{p.median_ms:.1f}",
                f"{p.median_tree_size:g}") for p in rep.planners])
