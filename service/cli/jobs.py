"""`hopper optimise` (the main job: handed to a runner that is up, else run here; a progress bar either way)
and `hopper jobs ...`."""

from __future__ import annotations

import click

from service.cli.common import (
    build,
    db_option,
    json_option,
    open_ctx,
    parse_grid,
    parse_numbers,
    parse_pair,
)
from service.cli.job_progress import (INTERRUPT_EXIT_SECONDS, bounded_interrupt, follow_runner,  # noqa: F401
                                     run_with_progress)  # (policy.py and the tests import them from here)
from service.cli.render import console, echo_json, table, when
from service.cli.robots import robot_filter_option, robot_option
from service.usecases.robots import robot_names
from service.usecases import jobs
from service.usecases.errors import InvalidRequest

OPTIMISE_FLAGS = {"fixed_points": "--fixed-point", "fixed_grid": "--fixed-grid", "grid": "--grid",
                  "levels": "--levels", "random": "--random", "max_force": "--max-force", "chunk_size": "--chunk-size",
                  "theta_bounds": "--theta-bounds"}


def parse_bounds(text: str, flag: str) -> tuple[float, float]:
    values = parse_numbers(text, flag)
    if len(values) != 2:
        raise InvalidRequest(f"{flag} must be two numbers LO,HI, got {text!r}")
    return values[0], values[1]


def parse_fixed_grid(text: str) -> jobs.FixedGrid:
    try:
        xs, ys = text.split(",")
        x0, x1, nx = xs.split(":")
        y0, y1, ny = ys.split(":")
        return jobs.FixedGrid(xdot=(float(x0), float(x1), int(nx)), y=(float(y0), float(y1), int(ny)))
    except ValueError as exc:
        detail = str(exc).splitlines()[-1].strip() if "validation error" in str(exc) else ""
        raise InvalidRequest(f"--fixed-grid must look like 1:7:8,1.2:1.8:5 (lo:hi:n for xdot, then y), got {text!r}"
                             + (f": {detail}" if detail else "")) from None


def print_report(report: jobs.JobReport) -> None:
    paper = report.paper
    rows = []
    for r in report.fixed_points:
        feas = f"{100 * r.n_feasible / max(r.n, 1):.1f} %"
        mc = f"{r.mean_mcot:.4f}" if r.mean_mcot is not None else "-"
        if r.paper_feasible is not None:
            feas += f" [{100 * r.paper_feasible:.1f} %]"
            mc += f" [{r.paper_mean_mcot:.4f}]"
        rows.append((f"({r.xdot:g}, {r.y:g})", f"{r.theta_star:.6f}", r.n, feas, mc, f"{r.solve_time:.2f}"))
    table("optimisation summary" + (" (paper's figures in brackets)" if paper else ""),
          ("fixed point", "θ*", "initial conditions", "feasible", "mean MCOT", "solver s"), rows)
    con = console()
    elapsed = (report.result or {}).get("elapsed")
    if paper:
        con.print(f"feasible off the fixed point: {100 * paper.feasible_off_fixed_point:.1f} % of "
                  f"{paper.off_fixed_point} (paper: {100 * paper.paper_feasible_off_fixed_point:.1f} %)")
        con.print(f"MCOT <= paper + 0.5 % on {100 * paper.mcot_within_0p5pct:.1f} % of the {paper.both_solved} "
                  f"rows both solved; median ratio ours/paper {paper.mcot_ratio_median:.3f}, "
                  f"largest {paper.mcot_ratio_max:.3f}")
        con.print(f"solver time {report.solve_time:.1f} s (summed over workers; paper: {paper.paper_seconds:,.0f} s)"
                  + (f", job wall time {elapsed:.1f} s" if elapsed else ""))
    elif report.fixed_points:
        con.print(f"solver time {report.solve_time:.1f} s summed over workers"
                  + (f", job wall time {elapsed:.1f} s" if elapsed else ""))


def register(cli: click.Group) -> None:
    @cli.command(short_help='Run the main job: optimal controls per initial condition.')
    @robot_option
    @click.option("--paper", is_flag=True, help="the paper's 7 fixed points on the 5x21 grid (on another robot: mapped "
                  "onto it)")
    @click.option("--fixed-point", "fixed_points", multiple=True, metavar="XDOT,Y",
                  help="a limit cycle's apex (repeatable)")
    @click.option("--fixed-grid", metavar="X0:X1:NX,Y0:Y1:NY", help="a grid of fixed points, e.g. 1:7:8,1.2:1.8:5")
    @click.option("--grid", metavar="LxA", help="levels x angles of the ROA grid (default 5x21)")
    @click.option("--levels", "levels_text", metavar="C1,C2,...", help="explicit grid levels in [0, c] (with --grid's angles)")
    @click.option("--random", "n_random", type=int, help="N random initial conditions per fixed point instead of the grid")
    @click.option("--seed", type=int, help="seed of --random (default 0)")
    @click.option("--alpha", type=float, help="required decay V_k+1 <= (1-alpha) V_k (default 0.9)")
    @click.option("--max-force", type=float, help="upper bound on P_c and P_r in N (default: the robot's, "
                  f"{jobs.DEFAULT_MAX_FORCE:g} for paper)")
    @click.option("--theta-bounds", metavar="LO,HI", help="foot angle bounds in rad (default: the robot's, {:g},{:g} "
                  "for paper)".format(*jobs.DEFAULT_THETA_BOUNDS))
    @click.option("--gradients", type=click.Choice(["exact", "fd"]), help="exact (default) or forward differences")
    @click.option("--solver", type=click.Choice(["neighbour", "legacy"]),
                  help="neighbour (default): warm starts from solved neighbours; legacy: every solve cold, as before")
    @click.option("--chunk-size", type=int, help=f"initial conditions per Ray task (default {jobs.DEFAULT_CHUNK_SIZE})")
    @db_option
    @click.option("--workers", type=int, help="CPUs of the private local Ray cluster (default: all)")
    @click.option("--ray-address", help="join this Ray cluster instead of starting one (default: $RAY_ADDRESS)")
    @click.option("--resume", "resume_id", type=int, metavar="JOB_ID", help="finish this job without recomputing stored rows")
    @click.option("--here", "--local", "here", is_flag=True, help="run the job in this process on a Ray cluster of its "
                  "own even when a runner is up (--workers, --ray-address and --resume imply it)")
    @json_option
    def optimise(robot, paper, fixed_points, fixed_grid, grid, levels_text, n_random, seed, alpha, max_force, theta_bounds,
                 gradients, solver, chunk_size, db_url, workers, ray_address, resume_id, here, as_json) -> None:
        """Solve Eqs. 5-7 for every initial condition of every fixed point, on Ray, into the store: handed to a
        job runner that is up for this store (`hopper runner`, `hopper serve`), else run here."""
        from service.usecases.runners import live_runner

        ctx = open_ctx(db_url, ray_num_cpus=workers, ray_address=ray_address)
        here = here or resume_id is not None or workers is not None or ray_address is not None
        runner = None if here else live_runner(ctx)
        if resume_id is not None:
            job = jobs.prepare_resume(ctx, resume_id, queue=False)
        else:
            req = build(jobs.OptimiseJobRequest, OPTIMISE_FLAGS, robot=robot, paper=paper,
                        fixed_points=[parse_pair(t, "--fixed-point") for t in fixed_points],
                        fixed_grid=parse_fixed_grid(fixed_grid) if fixed_grid else None,
                        grid=parse_grid(grid) if grid else None,
                        levels=parse_numbers(levels_text, "--levels") if levels_text else None,
                        random=n_random, seed=seed, alpha=alpha, max_force=max_force, chunk_size=chunk_size,
                        theta_bounds=parse_bounds(theta_bounds, "--theta-bounds") if theta_bounds else None,
                        gradients=gradients, solver=solver)
            job = jobs.submit_optimise(ctx, req, run_here=runner is None)
        ran = f"handed to {runner.name}" if runner is not None else "ran here on " + (
            f"the Ray cluster at {ctx.settings.ray_address}" if ctx.settings.ray_address else "a private Ray cluster")
        if job.status == jobs.JobStatus.COMPLETED:  # --resume of a finished job: nothing to run, no Ray started
            ran = "nothing to run: it was completed already"
            click.echo(f"job {job.id}: completed already, nothing to resume", err=True)
        else:
            n_fp = len(job.parameters["fixed_points"])
            click.echo(f"job {job.id}: {n_fp} fixed points x {job.n_total // max(n_fp, 1)} initial conditions "
                       f"= {job.n_total} optimisations -> {ctx.store.safe_url}", err=True)
            click.echo(f"job {job.id}: {ran.replace('ran here', 'running here', 1)}", err=True)
            if runner is None or not follow_runner(ctx, job.id):
                run_with_progress(ctx, job.id)
                ran = ran if runner is None else "ran here on a private Ray cluster (its runner did not finish it)"
        report = jobs.job_report(ctx, job.id)
        if as_json:
            return echo_json({"job_id": job.id, "ran": ran, "elapsed": (report.result or {}).get("elapsed"),
                              "fixed_points": report.fixed_points, "paper": report.paper,
                              "job": jobs.JobView.model_validate(jobs.require_job(ctx, job.id))})
        print_report(report)

    @cli.group("jobs", short_help='Optimisation and training jobs: list, show, cancel, delete.')
    def jobs_group() -> None:
        """Optimisation and training jobs: list, show, cancel, delete."""

    @jobs_group.command("list", short_help='List the jobs, newest first.')
    @db_option
    @json_option
    @click.option("--limit", type=int, help="newest N (default 100)")
    @click.option("--status", type=click.Choice([s.value for s in jobs.JobStatus]), help="only jobs in this status")
    @robot_filter_option
    def jobs_list(db_url, as_json, limit, status, robot) -> None:
        """The newest jobs first."""
        ctx = open_ctx(db_url)
        page = jobs.list_jobs(ctx, build(jobs.JobsQuery, limit=limit, status=status, robot=robot))
        names = robot_names(ctx)
        if as_json:
            return echo_json(page.items)
        table(f"jobs ({len(page.items)} of {page.total})",
              ("id", "robot", "kind", "status", "done / total", "infeasible", "created", "error"),
              [(j.id, names.get(j.robot_id, j.robot_id), j.kind.value, j.status.value, f"{j.n_done} / {j.n_total}",
                j.n_infeasible, when(j.created_at),
                (j.error or "")[:60]) for j in page.items], justify="left")

    @jobs_group.command("show", short_help='Show one job, its progress and its summary.')
    @click.argument("job_id", type=int)
    @db_option
    @json_option
    def jobs_show(job_id, db_url, as_json) -> None:
        """One job: parameters, progress and, for an optimisation, the summary per fixed point."""
        report = jobs.job_report(open_ctx(db_url), build_id(job_id))
        if as_json:
            return echo_json(report)
        j = report
        for k in ("id", "kind", "status", "n_total", "n_done", "n_infeasible", "created_at", "started_at", "finished_at",
                  "error", "result"):
            v = getattr(j, k)
            click.echo(f"{k:>12}: {v.value if hasattr(v, 'value') else v}")
        if report.fixed_points:
            print_report(report)

    @jobs_group.command("cancel", short_help='Cancel a queued or running job; its rows stay.')
    @click.argument("job_id", type=int)
    @db_option
    @json_option
    def jobs_cancel(job_id, db_url, as_json) -> None:
        """Cancel a queued or running job: its tasks stop, its rows stay; `hopper optimise --resume` finishes it."""
        j = jobs.cancel_job(open_ctx(db_url), build_id(job_id))
        if as_json:
            return echo_json(j)
        click.echo(f"job {j.id}: {j.status.value} ({j.n_done} of {j.n_total} rows kept)")

    @jobs_group.command("resume", short_help='Finish a cancelled or failed optimisation or funnels job here.')
    @click.argument("job_id", type=int)
    @db_option
    def jobs_resume(job_id, db_url) -> None:
        """Run the job here to its end (a progress bar on stderr); stored results are not recomputed."""
        ctx = open_ctx(db_url)
        job = jobs.prepare_resume(ctx, build_id(job_id), queue=False)
        if job.status == jobs.JobStatus.COMPLETED:
            click.echo(f"job {job.id}: completed already, nothing to resume", err=True)
        else:
            run_with_progress(ctx, job.id, resume=f"hopper jobs resume {job.id}",
                              infeasible=job.kind == jobs.JobKind.OPTIMISE)
        click.echo(f"job {job.id}: {jobs.require_job(ctx, job.id).status.value}")

    @jobs_group.command("delete", short_help='Delete a finished or cancelled job and its rows.')
    @click.argument("job_id", type=int)
    @db_option
    @json_option
    def jobs_delete(job_id, db_url, as_json) -> None:
        """Delete a finished or cancelled job and its rows (one transaction)."""
        d = jobs.delete_job(open_ctx(db_url), build_id(job_id))
        if as_json:
            return echo_json(d)
        click.echo(f"job {d.job_id} deleted with its {d.samples_deleted} rows")


def build_id(value: int) -> int:
    from service.usecases.errors import NotFound

    if value < 1:
        raise NotFound(f"no job with id {value}")
    return value
