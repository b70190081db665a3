"""Jobs, policies, plans and executions of two robots in one store never mix (issue 31): the paper's hopper and
the preset `small` (the paper's scaled by lam 0.5, mu 0.125), each with its own optimisation jobs, table, policy,
plans and executions; every listing by robot shows that robot's rows only, a plan uses its robot's latest policy,
and asking for the other robot's policy is a 409."""

from dataclasses import replace

import numpy as np
import pytest

from db.records import JobKind, JobStatus
from service.runner.drivers import run_job
from service.usecases import benchmarks, control, database, executions, inspection, jobs, plans, robots, scenarios, validation
from service.usecases.errors import Conflict
from tests.helpers import store_paper_table
from tests.service.usecases.conftest import QUICK_POLICY
from workers.jobspec import OptimiseJobSpec
from workers.model.robot import PAPER, SMALL, map_state, similarity
from workers.reference_data import PAPER_FIXED_POINTS, PAPER_SCENARIOS, load_table, paper_theta_star
from workers.trajopt import Bounds, OptimiseSettings
from workers.train import train_policy

#: The paper's scenario (2, 1.3) -> (5, 1.3), and its image on small.
START, GOAL = (2.0, 1.3), (5.0, 1.3)


def store_table_on(store, robot, robot_id: int) -> int:
    """The paper authors' 735 rows carried onto a dynamically similar robot (states, controls, next states in its
    units; V and MCOT are dimensionless), stored as a completed optimisation job of that robot."""
    u = similarity(PAPER, robot)
    t = load_table("paper_table.csv")
    lc = paper_theta_star()
    fps = [u.state(fp) for fp in PAPER_FIXED_POINTS]
    settings = OptimiseSettings.for_robot(robot, bounds=Bounds(theta=(0.0, 1.0), p_c=(0.0, robot.p_c_max),
                                                               p_r=(0.0, robot.p_r_max)))
    spec = OptimiseJobSpec(fixed_points=fps, settings=settings.as_dict())
    job_id = store.jobs.create(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=spec.n_total,
                               status=JobStatus.COMPLETED, robot_id=robot_id).id
    for paper_fp, fp in zip(PAPER_FIXED_POINTS, fps):
        sel = np.where((t["fixed_xdot"] == paper_fp[0]) & (t["fixed_y"] == paper_fp[1]))[0]
        fid = store.fixed_points.upsert(xdot=fp[0], y=fp[1], theta_star=lc[paper_fp], cycle_mcot=float(t["mcot"][sel[0]]),
                                        params=robot.params.as_dict(), robot_id=robot_id)
        rows = []
        for n, i in enumerate(sel):
            lv = float(t["level"][i])
            x, nxt = u.state((t["xdot"][i], t["y"][i])), u.state((t["next_xdot"][i], t["next_y"][i]))
            th, pc, pr = u.control((t["theta"][i], t["p_c"][i], t["p_r"][i]))
            dv = ((nxt[0] - fp[0]) / robot.s1) ** 2 + ((nxt[1] - fp[1]) / robot.s2) ** 2
            rows.append(dict(ic_index=n, level=lv, angle_index=int(t["angle_index"][i]), xdot=x[0], y=x[1], theta=th,
                             p_c=pc, p_r=pr, next_xdot=nxt[0], next_y=nxt[1], v_k=lv, v_next=float(dv),
                             step_mcot=float(t["mcot"][i]), feasible=bool(t["snopt_exitflag"][i] == 1),
                             status="fixed_point" if lv == 0 else "solved", message="paper, mapped", nit=0, nfev=0,
                             solve_time=0.0, worker="paper"))
        store.samples.upsert(job_id=job_id, fixed_point_id=fid, rows=rows)
    store.jobs.refresh_counts(job_id)
    return job_id


@pytest.fixture
def two(ctx, tmp_path, ray_cluster):
    """Both robots' tables and policies, and a tiny optimisation job of each run on Ray."""
    small = robots.add_robot(ctx, robots.RobotRequest(preset="small"))
    tiny = {"grid": (2, 4), "chunk_size": 8}
    # (3.5, 1.3): not one of the table's fixed points, so each robot's cycle there is found by its own job
    paper_opt = jobs.submit_optimise(ctx, jobs.OptimiseJobRequest(fixed_points=[(3.5, 1.3)], **tiny), run_here=True)
    small_fp = map_state((3.5, 1.3), PAPER, SMALL)
    small_opt = jobs.submit_optimise(ctx, jobs.OptimiseJobRequest(robot="small", fixed_points=[small_fp], **tiny),
                                     run_here=True)
    run_job(ctx, paper_opt.id)
    run_job(ctx, small_opt.id)
    paper_table = store_paper_table(ctx.store)
    small_table = store_table_on(ctx.store, SMALL, small.id)
    paper_policy = train_policy(ctx.store, job_ids=[paper_table], config=QUICK_POLICY, checkpoint_dir=tmp_path / "ck")
    small_config = replace(QUICK_POLICY, validation_points=(small_fp,))
    train = jobs.submit_train(ctx, jobs.TrainJobRequest(robot="small", job_ids=[small_table], verify_funnels=False),
                              run_here=True)
    spec = ctx.store.jobs.require(train.id).parameters
    ctx.store.jobs.update(train.id, parameters={**spec, "config": small_config.as_dict()})  # a quick fit
    small_policy = run_job(ctx, train.id)
    return dict(small=small, paper_opt=paper_opt.id, small_opt=small_opt.id, small_fp=small_fp,
                paper_table=paper_table, small_table=small_table, paper_policy=paper_policy.policy_id,
                small_policy=small_policy.policy_id)


def test_two_robots_in_one_store_never_mix(ctx, two):
    small_id = two["small"].id
    # the optimisation jobs: each robot's own, its settings its own
    small_job = jobs.job_report(ctx, two["small_opt"])
    assert small_job.robot_id == small_id and small_job.status.value == "completed" and small_job.n_done == 8
    assert small_job.parameters["settings"]["params"] == SMALL.params.as_dict()
    assert small_job.parameters["settings"]["bounds"]["p_c"] == [0.0, SMALL.p_c_max]
    assert small_job.parameters["settings"]["lyapunov"]["s2"] == SMALL.s2
    assert jobs.job_report(ctx, two["paper_opt"]).robot_id == 1
    listed = lambda name: {j.id for j in jobs.list_jobs(ctx, jobs.JobsQuery(robot=name)).items}
    small_jobs = {two["small_opt"], two["small_table"], ctx.store.policies.get(two["small_policy"],
                                                                               with_checkpoint=False).train_job_id}
    assert listed("small") == small_jobs
    assert listed("paper") == {two["paper_opt"], two["paper_table"]}
    assert listed(None) == listed("small") | listed("paper")
    # the limit cycles: small's at its own (mapped) apex states, found on its own model
    small_fps = inspection.fixed_points(ctx, inspection.FixedPointsQuery(robot="small"))
    assert {(f.xdot, f.y) for f in small_fps} == {two["small_fp"], *(map_state(p, PAPER, SMALL)
                                                                     for p in PAPER_FIXED_POINTS)}
    assert all(f.robot_id == small_id for f in small_fps)
    paper_fps = inspection.fixed_points(ctx, inspection.FixedPointsQuery(robot="paper"))
    assert {(f.xdot, f.y) for f in paper_fps} == {(3.5, 1.3), *PAPER_FIXED_POINTS}
    # the table by robot: small's rows are its table's and its tiny job's, in its own units
    page = inspection.samples(ctx, inspection.SamplesQuery(robot="small", limit=1000))
    assert page.total == ctx.store.samples.count() - 735 - 8 and {r.job_id for r in page.items} == {
        two["small_table"], two["small_opt"]}
    assert all(r.y <= SMALL.y_range[1] for r in page.items)
    exported = list(inspection.export_rows(ctx, inspection.ExportQuery(robot="paper", feasible=True)))
    assert exported and all(r.fixed_y >= 1.0 for r in exported)
    # theta* of corresponding cycles is the same angle (dynamic similarity; the solver's tolerance)
    mine = {(f.xdot, f.y): f.theta_star for f in small_fps}
    theirs = {(f.xdot, f.y): f.theta_star for f in paper_fps}
    assert mine[two["small_fp"]] == pytest.approx(theirs[(3.5, 1.3)], abs=1e-8)

    small_fp_of_table = map_state((3.5, 1.3), PAPER, SMALL)
    # the policies: small's trained on small's rows only
    small_policy = ctx.store.policies.get(two["small_policy"], with_checkpoint=False)
    assert small_policy.robot_id == small_id and small_policy.trained_on == [two["small_table"]]
    assert small_policy.meta["model_params"] == SMALL.params.as_dict()
    assert [p.id for p in inspection.list_policies(ctx, inspection.PoliciesQuery(robot="small")).items] == [
        two["small_policy"]]
    assert [p.id for p in inspection.list_policies(ctx, inspection.PoliciesQuery(robot="paper")).items] == [
        two["paper_policy"]]
    with pytest.raises(Conflict, match="belongs to another robot"):  # another robot's job to train on
        jobs.submit_train(ctx, jobs.TrainJobRequest(robot="small", job_ids=[two["paper_table"]]))

    # a funnels job for small's policy is small's, its funnels too; another robot's policy is a 409
    fj = jobs.submit_funnels(ctx, jobs.FunnelsJobRequest(robot="small", fixed_points=[small_fp_of_table], n=300),
                             run_here=True)
    assert fj.robot_id == small_id and fj.parameters["policy_id"] == two["small_policy"]
    run_job(ctx, fj.id)
    (funnel,) = ctx.store.funnels.list(two["small_policy"])
    assert funnel.robot_id == small_id and (funnel.fixed_xdot, funnel.fixed_y) == small_fp_of_table
    assert funnel.n == 300 and funnel.method == "hybrid"  # the default path (workers/funnel_steps.py)
    with pytest.raises(Conflict, match="belongs to the robot 'small', not 'paper'"):
        jobs.submit_funnels(ctx, jobs.FunnelsJobRequest(policy_id=two["small_policy"]))

    # plans: each robot's latest policy; the other's policy is a 409
    small_start, small_goal = map_state(START, PAPER, SMALL), map_state(GOAL, PAPER, SMALL)
    small_plan = plans.make_plan(ctx, plans.plan_request(robot="small", start=small_start, goal=small_goal, seed=1,
                                                        planner="rrt-robust", verify=True))
    # planned after small's policy: the newest policy of all is small's, the paper's plan uses the paper's
    paper_plan = plans.make_plan(ctx, plans.plan_request(start=START, goal=GOAL, seed=1, planner="rrt-robust"))
    assert small_plan.found and small_plan.policy_id == two["small_policy"], small_plan.message
    assert small_plan.verification is not None and small_plan.verification.verified
    assert paper_plan.found and paper_plan.policy_id == two["paper_policy"]
    assert all(SMALL.y_range[0] <= s.state[1] <= SMALL.y_range[1] for s in small_plan.steps)  # in small's box
    with pytest.raises(Conflict, match=f"policy {two['small_policy']} belongs to the robot 'small', not 'paper'"):
        plans.make_plan(ctx, plans.plan_request(start=START, goal=GOAL, policy_id=two["small_policy"]))
    with pytest.raises(Conflict, match="belongs to the robot 'paper', not 'small'"):
        plans.make_plan(ctx, plans.plan_request(robot="small", start=small_start, goal=small_goal,
                                                policy_id=two["paper_policy"]))
    assert ctx.store.plans.get(small_plan.id).robot_id == small_id and ctx.store.plans.get(paper_plan.id).robot_id == 1
    assert [p.id for p in plans.list_plans(ctx, plans.PlansQuery(robot="small")).items] == [small_plan.id]
    assert [p.id for p in plans.list_plans(ctx, plans.PlansQuery(robot="paper")).items] == [paper_plan.id]

    # an execution per robot, on its own plant; another robot named for a plan is a 409
    req = executions.ExecutionRequest(trials=2, plant="fast", hold=1, push_sigma=0.1)
    small_ex = executions.execute_plan(ctx, small_plan.id, req)
    paper_ex = executions.execute_plan(ctx, paper_plan.id, req)
    assert small_ex.robot_id == small_id and paper_ex.robot_id == 1
    with pytest.raises(Conflict, match="was made for the robot 'small', not 'paper'"):
        executions.execute_plan(ctx, small_plan.id, req.model_copy(update={"robot": "paper"}))
    assert small_plan.robot_id == small_id and plans.get_plan(ctx, small_plan.id).robot_id == small_id
    png = b"\x89PNG\r\n\x1a\n"  # drawn on small's own plane
    assert plans.plan_figure(ctx, small_plan.id)[:8] == png and executions.execution_figure(ctx, small_ex.id)[:8] == png
    by = lambda name: [e.id for e in executions.list_executions(ctx, executions.ExecutionsQuery(robot=name)).items]
    assert by("small") == [small_ex.id] and by("paper") == [paper_ex.id]

    # the paper's scenarios and a benchmark on small: mapped onto it, planned with its policy, stored as its own
    rep = scenarios.run_paper_scenarios(ctx, scenarios.ScenariosRequest(robot="small", seeds=1, planners=["rrt-goal"]))
    assert rep.policy_id == two["small_policy"]
    assert [tuple(r.start) for r in rep.rows] == [map_state(st, PAPER, SMALL) for st, _, _ in PAPER_SCENARIOS]
    bench = benchmarks.run_benchmark(ctx, benchmarks.BenchmarkRequest(
        robot="small", planners=["rrt-goal"], scenarios=[benchmarks.SCENARIO_NAMES[0]], seeds=1))
    assert bench.robot_id == small_id and bench.policy_id == two["small_policy"]
    assert ctx.store.plans.get(bench.runs[0].plan_id).request["start"] == list(small_start)
    assert [b.id for b in benchmarks.list_benchmarks(ctx, robot="small")] == [bench.id]
    assert benchmarks.list_benchmarks(ctx, robot="paper") == []

    # the control at a state of small's, from small's policy in small's units; Fig. 5 on small's mapped points
    c = control.control(ctx, control.ControlRequest(robot="small", state=map_state((3.2, 1.35), PAPER, SMALL),
                                                    fixed_point=small_fp_of_table))
    # V in small's ellipse units is the paper's: (0.3 / 1)^2 + (0.05 / 0.3)^2 (its axes scale with the robot)
    assert c.policy_id == two["small_policy"] and c.v_now == pytest.approx(0.09 + (0.05 / 0.3) ** 2, rel=1e-9)
    assert c.v_next is not None and c.v_next < c.v_now
    assert 0 < c.control[1] <= SMALL.p_c_max and 0 <= c.control[2] <= SMALL.p_r_max
    with pytest.raises(Conflict, match="belongs to the robot 'paper', not 'small'"):
        control.control(ctx, control.ControlRequest(robot="small", state=small_start, fixed_point=small_fp_of_table,
                                                    policy_id=two["paper_policy"]))
    report, _ = validation.validate_policy(ctx, validation.ValidateRequest(robot="small", grid=(3, 9), steps=0))
    assert report.policy_id == two["small_policy"]
    assert [r.fixed_point for r in report.rows] == [map_state(p, PAPER, SMALL) for p in ((3.5, 1.3), (2.0, 1.7),
                                                                                         (7.0, 1.3))]
    assert all(r.paper_policy is None for r in report.rows) and report.rows[0].below_0_3 > 0.5

    # the store counts rows per robot: everything of small's, nothing of the paper's under it
    usage = ctx.store.robots.usage(small_id)
    assert usage == {"jobs": 4, "fixed_points": 8, "policies": 1, "plans": 2, "executions": 1, "funnels": 1,
                     "benchmarks": 1}
    assert robots.show_robot(ctx, "small").usage == usage
    # `hopper db check` on both: small's cycles reproduce on its own model, each policy was trained on its own robot's
    # jobs, the rows per robot are said. (The authors' rows at V_k = 0 land at V = 1e-6 on our model, above their
    # bound 0, the paper's and their image on small alike: that item fails the same number of rows for each.)
    report = database.check_store(ctx)
    resim = "every feasible row re-simulates within its decay bound"
    assert all(i.ok for i in report.items if i.name != resim), [i for i in report.items if not i.ok]
    failed = next(i for i in report.items if i.name == resim)
    assert failed.n_failed % 2 == 0 and {f.split(",")[0] for f in failed.failures} <= {
        f"job {two['paper_table']}", f"job {two['small_table']}"}
    per_robot = next(i for i in report.items if i.name == "rows of a robot point only at rows of that robot")
    assert "small: 4 jobs, " in per_robot.note and "1 executions" in per_robot.note
    assert inspection.stats(ctx).robots["small"]["policies"] == 1
