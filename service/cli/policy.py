"""`hopper train`, `validate`, `predict`, `policies list`: the learned policy."""

from __future__ import annotations

from typing import get_args

import click

from service.cli.common import (
    build,
    db_option,
    json_option,
    open_ctx,
    output_option,
    parse_grid,
    parse_pair,
    policy_option,
    policy_ref,
)
from service.cli.render import echo_json, emit_csv, table, when, write_bytes
from service.cli.robots import robot_filter_option, robot_option
from service.usecases.robots import robot_names
from service.csvio import CsvInputError, read_numeric_csv
from service.usecases import funnels, inspection, jobs, model, validation
from service.usecases.errors import InvalidRequest
from workers.funnels import DEFAULT_FUNNEL_SAMPLES
from workers.validate import BIN_LABELS

PREDICT_IN = ("fixed_xdot", "fixed_y", "xdot", "y")


def print_validation(rows: list[validation.ValidationRow], title: str) -> None:
    out = []
    for r in rows:
        fp = r.fixed_point
        out.append((f"({fp[0]:g}, {fp[1]:g})", r.n, *[f"{100 * b:.1f}" for b in r.bins], f"{100 * r.below_0_1:.1f} %",
                    f"{100 * r.below_0_3:.1f} %", f"{100 * r.decreased:.1f} %", f"{r.max_v_next:.3f}",
                    f"{r.n_increasing} / {r.n}"))
        if r.paper_policy:
            p = r.paper_policy
            out.append(("  paper's policy", p.n, *[""] * len(BIN_LABELS), f"{100 * p.below_0_1:.1f} %",
                        f"{100 * p.below_0_3:.1f} %", f"{100 * p.decreased:.1f} %", f"{p.max_v_next:.3f}", ""))
    table(title, ("fixed point", "n", *BIN_LABELS, "< 0.1", "< 0.3", "V decreased", "max V", "V rose in further steps"),
          out)


def print_funnels(report: funnels.FunnelsReport) -> None:
    rows = [(f"({f.fixed_xdot:g}, {f.fixed_y:g})", f"{f.c:g}", f"{f.c_star:.3f}", f.n, f"{f.n_met_within} / {f.n_within}",
             f"{100 * f.lower_bound:.2f} %", f"{100 * f.share_met:.1f} %", f"{100 * f.share_strict:.1f} %")
            for f in report.funnels]
    table(f"policy {report.policy_id}, {report.controller}: verified funnels, c* on {report.verified} of "
          f"{len(report.funnels)} fixed points", ("fixed point", "c", "c*", "n", "met within c*", "lower bound",
                                                  "met (all n)", "Eq. 7 strict (all n)"), rows)


def validate_funnels(ctx, robot, policy_id, controller, samples, seed, fixed_points, plot_path, as_json) -> None:
    from service.cli.jobs import run_with_progress

    report = funnels.policy_funnels(ctx, policy_id, controller, robot=robot)
    if not report.funnels:
        req = build(jobs.FunnelsJobRequest, {"n": "--samples", "fixed_points": "--fixed-point"},
                    robot=robot, policy_id=report.policy_id, controller=controller, fixed_points=fixed_points,
                    **{k: v for k, v in (("n", samples), ("seed", seed)) if v is not None})
        job = jobs.submit_funnels(ctx, req, run_here=True)
        click.echo(f"job {job.id}: verifying the funnels of policy {report.policy_id} ({controller}) on "
                   f"{job.n_total} fixed points", err=True)
        run_with_progress(ctx, job.id, resume=f"hopper jobs resume {job.id}", infeasible=False)
        report = funnels.policy_funnels(ctx, report.policy_id, controller)
    if plot_path:
        write_bytes(plot_path, funnels.funnels_figure(ctx, report.policy_id, controller))
    if as_json:
        return echo_json(report.model_dump(mode="json"))
    print_funnels(report)


def register(cli: click.Group) -> None:
    @cli.command(short_help='Fit the policy to the stored optimisation table.')
    @robot_option
    @click.option("--job", "job_ids", type=int, multiple=True,
                  help="optimisation job(s) of the robot to train on (default: all of the robot's)")
    @db_option
    @click.option("--seed", type=int, help="seed of the first network (default 0)")
    @click.option("--epochs", type=int, help="Adam epochs (default 1500): full-batch on a table of up to 5,000 rows, "
                  "else at most this many of mini-batches, early stopping on held-out rows ending it sooner")
    @click.option("--ensemble", type=int, help="networks averaged (default 3)")
    @click.option("--sample", type=int, metavar="N",
                  help="fit on a seeded sample of N feasible rows (default: every feasible row)")
    @click.option("--cpus", type=int, help="threads for the fit (default: one per member); the fit is the same")
    @click.option("--checkpoint-dir", help="where checkpoint files go (default: $HOPPER_CHECKPOINT_DIR or ./checkpoints)")
    @click.option("--funnels/--no-funnels", "verify_funnels", default=True, show_default=True,
                  help="then verify the new policy's funnels (c* per fixed point of its table: a funnels job, handed "
                  "to a job runner up for this store, else run here)")
    @click.option("--funnel-samples", type=int, help="states sampled per fixed point by that verification (default 2000)")
    @click.option("--funnel-method", type=click.Choice(["hybrid", "reference"]),
                  help="the path that verification steps its states on (default hybrid: the reference path where it "
                       "decides; reference: on every state, as before, the same c*)")
    @click.option("--here", is_flag=True, help="run the funnels job here even when a job runner is up")
    @json_option
    def train(robot, job_ids, db_url, seed, epochs, ensemble, sample, cpus, checkpoint_dir, verify_funnels, funnel_samples,
              funnel_method, here, as_json) -> None:
        """Fit the policy u = f(x_i, x_k) to the stored table, validate it (Fig. 5), store it; then verify its
        funnels (`hopper validate --funnels` shows them)."""
        from service.cli.job_progress import run_chained
        from service.runner.drivers import run_job

        ctx = open_ctx(db_url, checkpoint_dir=checkpoint_dir)
        req = build(jobs.TrainJobRequest, {"job_ids": "--job"}, robot=robot, job_ids=list(job_ids), seed=seed, epochs=epochs,
                    ensemble=ensemble, sample=sample, cpus=cpus, verify_funnels=verify_funnels, funnel_samples=funnel_samples,
                    funnel_method=funnel_method)
        job = jobs.submit_train(ctx, req, run_here=True)
        out = run_job(ctx, job.id, log=lambda m: click.echo(m, err=True))
        ran = None
        if out.funnels_job_id is not None:
            ran = run_chained(ctx, out.funnels_job_id, f"the funnels of policy {out.policy_id}", here=here)
        if as_json:
            return echo_json({"job_id": job.id, **out.__dict__, "funnels_ran": ran})
        click.echo(f"policy {out.policy_id} (sha256 {out.sha256[:12]}...) trained on {out.n_rows} rows of jobs "
                   f"{out.job_ids} in {out.train_seconds:.1f} s; loss {out.loss['final']:.2e} "
                   f"(predicting the mean: {out.loss['mse_of_mean']:.2e}); checkpoint {out.path}")
        print_validation(validation.validation_rows(out.validation),
                         f"policy {out.policy_id}: V(x_k+1) after one step (Fig. 5), % per bin")
        if out.funnels_job_id is not None:
            print_funnels(funnels.policy_funnels(ctx, out.policy_id))

    @cli.command(short_help="Validate a policy as the paper's Fig. 5 does.")
    @robot_option
    @policy_option
    @db_option
    @click.option("--fixed-point", "fixed_points", multiple=True, metavar="XDOT,Y",
                  help="validation fixed point (repeatable; default (3.5,1.3) (2,1.7) (7,1.3), mapped onto another "
                       "robot)")
    @click.option("--grid", default="11x41", show_default=True, metavar="LxA")
    @click.option("--steps", type=int, help="further steps on the same fixed point (default 10)")
    @click.option("--funnels", "show_funnels", is_flag=True,
                  help="the verified levels c* per fixed point instead (computed here by a funnels job when none "
                       "is stored; --fixed-point limits a new job to those points)")
    @click.option("--controller", type=click.Choice(get_args(funnels.FunnelController)), default="policy",
                  show_default=True,
                  help="with --funnels: whose funnels (online: the trajectory optimisation solved at every state)")
    @click.option("--samples", type=int, help=f"with --funnels: states per fixed point (default {DEFAULT_FUNNEL_SAMPLES})")
    @click.option("--seed", type=int, help="with --funnels: the samples' seed (default 0)")
    @output_option("--plot", "plot_path", help="write the Fig. 5 histogram (PNG); with --funnels, the funnels")
    @json_option
    def validate(robot, policy, db_url, fixed_points, grid, steps, show_funnels, controller, samples, seed, plot_path,
                 as_json) -> None:
        """One step (and further steps) from the grid of initial conditions with the policy's controls.

        With --funnels: the region of attraction verified per fixed point, c* (workers/funnels.py)."""
        if show_funnels:
            return validate_funnels(open_ctx(db_url), robot, policy_ref(policy), controller, samples, seed,
                                    [parse_pair(t, "--fixed-point") for t in fixed_points] or None, plot_path, as_json)
        req = build(validation.ValidateRequest, {"policy_id": "--policy", "fixed_points": "--fixed-point"},
                    robot=robot, policy_id=policy_ref(policy), grid=parse_grid(grid),
                    fixed_points=[parse_pair(t, "--fixed-point") for t in fixed_points] or None, steps=steps)
        report, results = validation.validate_policy(open_ctx(db_url), req)
        if plot_path:
            validation.validation_figure(results, plot_path, policy_id=report.policy_id, grid=req.grid)
            click.echo(f"wrote {plot_path}", err=True)
        if as_json:
            return echo_json({"policy_id": report.policy_id, "results": report.rows})
        print_validation(report.rows, f"policy {report.policy_id}: V(x_k+1) after one step, % per bin")

    @cli.command(short_help="Predict the policy's control for each row of a CSV file.")
    @robot_option
    @policy_option
    @db_option
    @click.option("--input", "input_path", required=True, type=click.Path(dir_okay=False),
                  help="CSV: fixed_xdot,fixed_y,xdot,y")
    @output_option("--output", "output_path", help="CSV to write (default: stdout)")
    def predict(robot, policy, db_url, input_path, output_path) -> None:
        """The policy's control (theta, p_c, p_r) for each row of a CSV file."""
        try:
            data = read_numeric_csv(input_path, PREDICT_IN)
        except CsvInputError as exc:
            raise InvalidRequest(str(exc)) from None
        u, _ = model.predict(open_ctx(db_url), data[:, :2], data[:, 2:], policy=policy_ref(policy), robot=robot)
        rows = ((*data[i], *u[i]) for i in range(len(data)))
        emit_csv(output_path, (*PREDICT_IN, "theta", "p_c", "p_r"), rows, f": {len(data)} rows")

    @cli.group(short_help='Trained policies in the store.')
    def policies() -> None:
        """Trained policies in the store."""

    @policies.command("list", short_help='List the trained policies, newest first.')
    @db_option
    @json_option
    @robot_filter_option
    def policies_list(db_url, as_json, robot) -> None:
        ctx = open_ctx(db_url)
        rows = inspection.list_policies(ctx, build(inspection.PoliciesQuery, limit=1000, robot=robot)).items
        names = robot_names(ctx)
        if as_json:
            return echo_json([{"id": r.id, "robot": names.get(r.robot_id, r.robot_id), "created_at": r.created_at, "sha256": r.sha256, "n_rows": r.n_rows,
                               "train_job_id": r.train_job_id, "trained_on": r.trained_on,
                               "valid": r.valid, "validation": r.meta.get("validation")}
                              for r in rows])
        table(f"policies ({len(rows)})", ("id", "robot", "created", "rows", "trained on jobs", "training job",
                                          "< 0.1 per validation point", "sha256", "valid"),
              [(r.id, names.get(r.robot_id, r.robot_id), when(r.created_at), r.n_rows, ", ".join(map(str, r.trained_on or [])) or "-", r.train_job_id or "-",
                " ".join(f"{100 * v['below_0_1']:.0f}%" for v in r.meta.get("validation", [])), r.sha256[:12], r.valid)
               for r in rows], justify="left")
