"""The `hopper` command: the composition root. It parses, calls into workers/db/service, prints.

Heavy imports (ray, torch, fastapi) happen inside the commands that need them, so that
`hopper --help` and the model commands start fast.
"""

from __future__ import annotations

import json
import sys

import click

from service.csvio import CsvInputError, read_numeric_csv, write_csv


def _fail(message: str, code: int = 2) -> None:
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


def _echo_json(obj) -> None:
    click.echo(json.dumps(obj, indent=2, default=float))


def _emit_csv(output_path: str | None, header, rows, done: str = "") -> None:
    """CSV to the file given, else to standard output (then no note on stderr)."""
    if output_path:
        with open(output_path, "w", newline="") as f:
            write_csv(f, header, rows)
        click.echo(f"wrote {output_path}{done}", err=True)
    else:
        write_csv(sys.stdout, header, rows)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def cli() -> None:
    """Feedback motion planning of a spring-mass hopper with composed orbital Lyapunov functions."""


# --------------------------------------------------------------------------- the model
SIM_IN = ("xdot", "y", "theta", "p_c", "p_r")


@cli.command()
@click.option("--input", "input_path", required=True, type=click.Path(dir_okay=False), help="CSV with columns xdot,y,theta,p_c,p_r")
@click.option("--output", "output_path", type=click.Path(dir_okay=False, writable=True), help="CSV to write (default: standard output)")
@click.option("--reference", is_flag=True, help="use the accurate solve_ivp path instead of the fast one")
def simulate(input_path: str, output_path: str | None, reference: bool) -> None:
    """One apex-to-apex step for each row of a CSV file."""
    from workers.model import apex_map

    try:
        data = read_numeric_csv(input_path, SIM_IN)
    except CsvInputError as exc:
        _fail(str(exc))
    batch = apex_map(data[:, :2], data[:, 2:], method="reference" if reference else "fast")
    reasons = batch.reasons()
    rows = (
        (*data[i], batch.next_states[i, 0], batch.next_states[i, 1], batch.mcot[i], bool(batch.ok[i]), reasons[i])
        for i in range(len(batch))
    )
    header = (*SIM_IN, "next_xdot", "next_y", "mcot", "ok", "reason")
    _emit_csv(output_path, header, rows, f": {len(batch)} rows, {int(batch.ok.sum())} ok")


@cli.command("limit-cycle")
@click.argument("xdot", type=float, required=False)
@click.argument("y", type=float, required=False)
@click.option("--paper", is_flag=True, help="the paper's 7 limit cycles, next to the paper's theta*")
@click.option("--json", "as_json", is_flag=True, help="print JSON")
def limit_cycle(xdot: float | None, y: float | None, paper: bool, as_json: bool) -> None:
    """theta* (P_c = P_r = 0) of the limit cycle through the apex state (XDOT, Y), and its MCOT."""
    from workers.model import NoLimitCycleError, find_limit_cycle

    if paper:
        _print_paper_limit_cycles(as_json)
        return
    if xdot is None or y is None:
        _fail("give XDOT and Y (or --paper)")
    try:
        lc = find_limit_cycle(xdot, y)
    except (NoLimitCycleError, ValueError) as exc:
        _fail(str(exc), code=1)
    if as_json:
        _echo_json({"xdot": lc.xdot, "y": lc.y, "theta_star": lc.theta, "mcot": lc.mcot, "one_step_error": lc.error})
    else:
        click.echo(f"fixed point ({lc.xdot:g}, {lc.y:g}): theta* = {lc.theta:.15f} rad, MCOT = {lc.mcot:.9f}, "
                   f"one-step error {lc.error:.1e}")


def _print_paper_limit_cycles(as_json: bool) -> None:
    from rich.table import Table

    from workers.model import find_limit_cycle
    from workers.reference_data import load_table

    ref = load_table("paper_limit_cycles.csv")
    out = []
    for xd, yy, paper_theta in zip(ref["fixed_xdot"], ref["fixed_y"], ref["theta_star"]):
        lc = find_limit_cycle(float(xd), float(yy))
        out.append({"xdot": lc.xdot, "y": lc.y, "theta_star": lc.theta, "paper_theta_star": float(paper_theta),
                    "difference": lc.theta - float(paper_theta), "mcot": lc.mcot, "one_step_error": lc.error})
    if as_json:
        _echo_json(out)
        return
    table = Table(title="The paper's 7 limit cycles (P_c = P_r = 0)")
    for col in ("fixed point", "θ* (ours)", "θ* (paper)", "difference", "MCOT", "one-step error"):
        table.add_column(col, justify="right")
    for r in out:
        table.add_row(f"({r['xdot']:g}, {r['y']:g})", f"{r['theta_star']:.12f}", f"{r['paper_theta_star']:.12f}",
                      f"{r['difference']:+.1e}", f"{r['mcot']:.6f}", f"{r['one_step_error']:.1e}")
    _console().print(table)


# --------------------------------------------------------------------------- the store
def db_option(f):
    return click.option("--db", "db_url", envvar="HOPPER_DATABASE_URL", default=None,
                        help="database URL (default: $HOPPER_DATABASE_URL or sqlite:///hopper.db)")(f)


def _open_store(db_url: str | None, migrate: bool | None = None):
    from db.store import Store, StoreError

    try:
        return Store(db_url, migrate=migrate)
    except StoreError as exc:
        _fail(str(exc), code=1)


def _console(stderr: bool = False):
    from rich.console import Console

    # A fixed width when not on a terminal, so that piped tables are not cut.
    f = sys.stderr if stderr else sys.stdout
    return Console(file=f, width=None if f.isatty() else 140)


def _parse_pair(text: str, what: str) -> tuple[float, float]:
    import math

    parts = text.split(",")
    try:
        a, b = (float(p) for p in parts)
    except ValueError:
        raise click.BadParameter(f"{what} must be two numbers XDOT,Y, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise click.BadParameter(f"{what} must be finite, got {text!r}")
    return (a, b)


def _parse_grid(text: str) -> tuple[int, int]:
    try:
        a, b = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"--grid must look like 5x21 (levels x angles), got {text!r}") from None
    if a < 1 or b < 1:
        raise click.BadParameter("--grid needs at least 1 level and 1 angle")
    return a, b


def _parse_fixed_grid(text: str) -> list[tuple[float, float]]:
    import numpy as np

    try:
        xs, ys = text.split(",")
        x0, x1, nx = xs.split(":")
        y0, y1, ny = ys.split(":")
        return [(float(a), float(b)) for a in np.linspace(float(x0), float(x1), int(nx))
                for b in np.linspace(float(y0), float(y1), int(ny))]
    except ValueError:
        raise click.BadParameter(f"--fixed-grid must look like 1:7:8,1.2:1.8:5, got {text!r}") from None


@cli.group()
def db() -> None:
    """The result store: migrate, inspect, export."""


@db.command("upgrade")
@db_option
def db_upgrade(db_url: str | None) -> None:
    """Apply the Alembic migrations (the embedded SQLite database is migrated on first use)."""
    store = _open_store(db_url, migrate=True)
    click.echo(f"{store.safe_url}: at revision {store.stats()['revision']}")


@db.command("stats")
@db_option
@click.option("--json", "as_json", is_flag=True)
def db_stats(db_url: str | None, as_json: bool) -> None:
    """Row counts of every table."""
    st = _open_store(db_url).stats()
    if as_json:
        _echo_json(st)
        return
    for k, v in st.items():
        click.echo(f"{k:>17}: {v}")


@db.command("export")
@db_option
@click.option("--job", "job_id", type=int, help="only this job's rows")
@click.option("--feasible-only", is_flag=True)
@click.option("--format", "fmt", type=click.Choice(["csv"]), default="csv")
@click.option("--output", "output_path", type=click.Path(dir_okay=False), help="file to write (default: stdout)")
def db_export(db_url, job_id, feasible_only, fmt, output_path) -> None:
    """The samples joined with their fixed points, as CSV."""
    from db.store import EXPORT_COLUMNS

    store = _open_store(db_url)
    if job_id is not None and store.get_job(job_id) is None:
        _fail(f"no job with id {job_id}", code=1)
    rows = store.export_rows(job_id=job_id, feasible=True if feasible_only else None)
    _emit_csv(output_path, EXPORT_COLUMNS, rows)


# --------------------------------------------------------------------------- jobs
def _job_json(job: dict) -> dict:
    from db.store import isoformat

    return {k: isoformat(v) for k, v in job.items()}


@cli.group()
def jobs() -> None:
    """Optimisation and training jobs."""


@jobs.command("list")
@db_option
@click.option("--json", "as_json", is_flag=True)
@click.option("--limit", type=int, default=50)
def jobs_list(db_url, as_json, limit) -> None:
    """The newest jobs first."""
    rows = _open_store(db_url).list_jobs(limit=limit)
    if as_json:
        _echo_json([_job_json(j) for j in rows])
        return
    from rich.table import Table

    t = Table(title=f"jobs ({len(rows)})")
    for c in ("id", "kind", "status", "done / total", "infeasible", "created", "error"):
        t.add_column(c)
    for j in rows:
        t.add_row(str(j["id"]), j["kind"], j["status"], f"{j['n_done']} / {j['n_total']}", str(j["n_failed"]),
                  j["created_at"].strftime("%Y-%m-%d %H:%M:%S"), (j["error"] or "")[:60])
    _console().print(t)


@jobs.command("show")
@click.argument("job_id", type=int)
@db_option
@click.option("--json", "as_json", is_flag=True)
def jobs_show(job_id, db_url, as_json) -> None:
    """One job: parameters, progress and, for an optimisation, the summary per fixed point."""
    store = _open_store(db_url)
    job = store.get_job(job_id)
    if job is None:
        _fail(f"no job with id {job_id}", code=1)
    summary = store.job_summary(job_id=job_id) if job["kind"] == "optimise" else []
    if as_json:
        _echo_json({**_job_json(job), "fixed_points": summary})
        return
    for k in ("id", "kind", "status", "n_total", "n_done", "n_failed", "created_at", "started_at", "finished_at",
              "error", "result"):
        click.echo(f"{k:>12}: {job[k]}")
    if summary:
        _print_optimise_summary(summary, paper=None)


# --------------------------------------------------------------------------- the main job
@cli.command()
@click.option("--paper", is_flag=True, help="the paper's 7 fixed points on the 5x21 grid")
@click.option("--fixed-point", "fixed_points", multiple=True, metavar="XDOT,Y", help="a limit cycle's apex (repeatable)")
@click.option("--fixed-grid", metavar="X0:X1:NX,Y0:Y1:NY", help="a grid of fixed points, e.g. 1:7:8,1.2:1.8:5")
@click.option("--grid", "grid", metavar="LxA", help="levels x angles of the ROA grid (default 5x21)")
@click.option("--levels", "levels_text", metavar="C1,C2,...", help="explicit grid levels in [0, c] (with --grid's angles)")
@click.option("--random", "n_random", type=int, help="N random initial conditions per fixed point instead of the grid")
@click.option("--seed", type=int, default=0, show_default=True, help="seed of --random")
@click.option("--alpha", type=float, default=0.9, show_default=True, help="required decay V_k+1 <= (1-alpha) V_k")
@click.option("--max-force", type=float, default=10000.0, show_default=True, help="upper bound on P_c and P_r (N)")
@click.option("--chunk-size", type=int, default=35, show_default=True, help="initial conditions per Ray task")
@db_option
@click.option("--workers", type=int, help="CPUs of the local Ray cluster (default: all)")
@click.option("--ray-address", envvar="RAY_ADDRESS", help="join this Ray cluster instead of starting one")
@click.option("--resume", "resume_id", type=int, metavar="JOB_ID", help="finish this job without recomputing stored rows")
@click.option("--json", "as_json", is_flag=True, help="print the summary as JSON")
def optimise(paper, fixed_points, fixed_grid, grid, levels_text, n_random, seed, alpha, max_force, chunk_size, db_url, workers,
             ray_address, resume_id, as_json) -> None:
    """Solve Eqs. 5-7 for every initial condition of every fixed point, on Ray, into the store."""
    from workers.fanout import OptimiseJobSpec, build_optimise_spec
    from workers.reference_data import PAPER_FIXED_POINTS

    store = _open_store(db_url)
    if resume_id is not None:
        job = store.get_job(resume_id)
        if job is None:
            _fail(f"no job with id {resume_id}", code=1)
        if job["kind"] != "optimise":
            _fail(f"job {resume_id} is a {job['kind']} job", code=1)
        job_id = resume_id
        spec = OptimiseJobSpec.from_dict(job["parameters"])
    else:
        fps = [_parse_pair(t, "--fixed-point") for t in fixed_points]
        if fixed_grid:
            fps += _parse_fixed_grid(fixed_grid)
        if not (fps or paper):
            _fail("give --paper, --fixed-point XDOT,Y, --fixed-grid or --resume JOB_ID")
        if n_random is not None and n_random < 1:
            _fail("--random needs N >= 1")
        levels = None
        if levels_text:
            try:
                levels = [float(v) for v in levels_text.split(",")]
            except ValueError:
                _fail(f"--levels must be numbers separated by commas, got {levels_text!r}")
        try:
            spec = build_optimise_spec(paper=paper, fixed_points=fps, grid=_parse_grid(grid) if grid else (5, 21),
                                       levels=levels, random=n_random, seed=seed, alpha=alpha, max_force=max_force,
                                       chunk_size=chunk_size)
        except ValueError as exc:
            _fail(str(exc))
        job_id = store.create_job(kind="optimise", parameters=spec.as_dict(), n_total=spec.n_total)["id"]
    click.echo(f"job {job_id}: {len(spec.fixed_points)} fixed points x {spec.n_per_fixed_point()} initial conditions "
               f"= {spec.n_total} optimisations -> {store.safe_url}", err=True)
    summary = _run_with_progress(store, job_id, ray_address, workers)
    if as_json:
        _echo_json({**summary, "job": _job_json(store.get_job(job_id))})
        return
    is_paper_grid = spec.sampler == {"kind": "grid", "levels": 5, "angles": 21} and \
        set(map(tuple, spec.fixed_points)) >= set(PAPER_FIXED_POINTS) and alpha_is_paper(spec)
    comparison = None
    if is_paper_grid:
        from workers.compare import compare_with_paper

        from db.store import EXPORT_COLUMNS

        rows = [dict(zip(EXPORT_COLUMNS, r)) for r in store.export_rows(job_id=job_id)]
        comparison = compare_with_paper(rows)
    _print_optimise_summary(summary["fixed_points"], paper=comparison, elapsed=summary["elapsed"])


def alpha_is_paper(spec) -> bool:
    return abs(spec.settings["lyapunov"]["alpha"] - 0.9) < 1e-12


def _run_with_progress(store, job_id: int, ray_address, workers) -> dict:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from workers.fanout import JobFailed, run_optimise_job

    with Progress(TextColumn("[bold]job {task.fields[job]}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("infeasible {task.fields[failed]}"), TimeElapsedColumn(),
                  console=_console(stderr=True), transient=False) as bar:
        task = bar.add_task("optimise", total=None, job=job_id, failed=0)

        def on_progress(p):
            bar.update(task, total=p.n_total, completed=p.n_done, failed=p.n_failed)

        try:
            return run_optimise_job(store, job_id, ray_address=ray_address, num_cpus=workers, on_progress=on_progress)
        except KeyboardInterrupt:
            bar.stop()
            click.echo(f"\ninterrupted: job {job_id} cancelled; its stored rows are kept. "
                       f"Finish it with: hopper optimise --resume {job_id}", err=True)
            sys.exit(130)
        except JobFailed as exc:
            bar.stop()
            _fail(f"job {job_id} failed: {exc}", code=1)


def _print_optimise_summary(fixed_points: list[dict], paper: dict | None, elapsed: float | None = None) -> None:
    from rich.table import Table

    t = Table(title="optimisation summary" + (" (paper's figures in brackets)" if paper else ""))
    for c in ("fixed point", "θ*", "initial conditions", "feasible", "mean MCOT", "solver s"):
        t.add_column(c, justify="right")
    for r in fixed_points:
        fp = (r["xdot"], r["y"])
        feas = f"{100 * r['n_feasible'] / max(r['n'], 1):.1f} %"
        mc = f"{r['mean_mcot']:.4f}" if r["mean_mcot"] is not None else "-"
        if paper and fp in paper["per_fixed_point"]:
            pp = paper["per_fixed_point"][fp]
            feas += f" [{100 * pp['paper_feasible']:.1f} %]"
            mc += f" [{pp['paper_mean_mcot']:.4f}]"
        t.add_row(f"({r['xdot']:g}, {r['y']:g})", f"{r['theta_star']:.6f}", str(r["n"]), feas, mc,
                  f"{r['solve_time']:.2f}")
    con = _console()
    con.print(t)
    total_solve = sum(r["solve_time"] for r in fixed_points)
    if paper:
        from workers.compare import PAPER_SECONDS

        con.print(f"feasible off the fixed point: {100 * paper['feasible_off_fixed_point']:.1f} % of "
                  f"{paper['off_fixed_point']} (paper: {100 * paper['paper_feasible_off_fixed_point']:.1f} %)")
        con.print(f"MCOT <= paper + 0.5 % on {100 * paper['mcot_within_0p5pct']:.1f} % of the {paper['both_solved']} "
                  f"rows both solved; median ratio ours/paper {paper['mcot_ratio_median']:.3f}, "
                  f"largest {paper['mcot_ratio_max']:.3f}")
        con.print(f"solver time {total_solve:.1f} s (summed over workers; paper: {PAPER_SECONDS:,.0f} s)"
                  + (f", job wall time {elapsed:.1f} s" if elapsed else ""))
    elif elapsed:
        con.print(f"solver time {total_solve:.1f} s summed over workers, job wall time {elapsed:.1f} s")


# --------------------------------------------------------------------------- the policy
PAPER_FIG5_7_13 = {"below_0_1": 0.676, "below_0_3": 0.980, "decreased": 0.998, "max_v_next": 0.349}


def _checkpoint_dir(value: str | None) -> str:
    import os

    return value or os.environ.get("HOPPER_CHECKPOINT_DIR", "checkpoints")


def _print_validation(results: list[dict], title: str) -> None:
    from rich.table import Table

    from workers.validate import BIN_LABELS

    t = Table(title=title)
    for c in ("fixed point", "n", *BIN_LABELS, "< 0.1", "< 0.3", "V decreased", "max V", "V rose in further steps"):
        t.add_column(c, justify="right")
    for r in results:
        fp = tuple(r["fixed_point"])
        t.add_row(f"({fp[0]:g}, {fp[1]:g})", str(r["n"]), *[f"{100 * b:.1f}" for b in r["bins"]],
                  f"{100 * r['below_0_1']:.1f} %", f"{100 * r['below_0_3']:.1f} %", f"{100 * r['decreased']:.1f} %",
                  f"{r['max_v_next']:.3f}", f"{r['n_increasing']} / {r['n']}")
        if fp == (7.0, 1.3):
            p = PAPER_FIG5_7_13
            t.add_row("  paper's policy", "450", *[""] * len(BIN_LABELS), f"{100 * p['below_0_1']:.1f} %",
                      f"{100 * p['below_0_3']:.1f} %", f"{100 * p['decreased']:.1f} %", f"{p['max_v_next']:.3f}", "")
    _console().print(t)


@cli.command()
@click.option("--job", "job_ids", type=int, multiple=True, help="optimisation job(s) to train on (default: all with the current model)")
@db_option
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--epochs", type=int, default=1500, show_default=True, help="Adam epochs (then L-BFGS)")
@click.option("--ensemble", type=click.IntRange(1, 20), default=3, show_default=True, help="networks averaged")
@click.option("--checkpoint-dir", help="where checkpoint files go (default: $HOPPER_CHECKPOINT_DIR or ./checkpoints)")
@click.option("--json", "as_json", is_flag=True)
def train(job_ids, db_url, seed, epochs, ensemble, checkpoint_dir, as_json) -> None:
    """Fit the policy u = f(x_i, x_k) to the stored table, validate it (Fig. 5), store it."""
    from db.store import StoreError
    from workers.train import TrainConfig, run_train_job

    store = _open_store(db_url)
    if epochs < 1:
        _fail("--epochs must be >= 1")
    for j in job_ids:
        job = store.get_job(j)
        if job is None or job["kind"] != "optimise":
            _fail(f"no optimisation job with id {j}", code=1)
    cfg = TrainConfig(seed=seed, epochs=epochs, ensemble=ensemble)
    job = store.create_job(kind="train", n_total=1, parameters={
        "job_ids": list(job_ids), "config": cfg.as_dict(), "checkpoint_dir": _checkpoint_dir(checkpoint_dir)})
    try:
        out = run_train_job(store, job["id"], log=lambda m: click.echo(m, err=True))
    except StoreError as exc:
        _fail(str(exc), code=1)
    if as_json:
        _echo_json({"job_id": job["id"], **out})
        return
    click.echo(f"policy {out['policy_id']} (sha256 {out['sha256'][:12]}...) trained on {out['n_rows']} rows of jobs "
               f"{out['job_ids']} in {out['train_seconds']:.1f} s; loss {out['loss']['final']:.2e} "
               f"(predicting the mean: {out['loss']['mse_of_mean']:.2e}); checkpoint {out['path']}")
    _print_validation(out["validation"], f"policy {out['policy_id']}: V(x_k+1) after one step (Fig. 5), % per bin")


def _load_policy_or_fail(store, policy: str):
    from db.store import StoreError
    from workers.policy import CheckpointError, load_policy

    try:
        return load_policy(store, policy)
    except (StoreError, CheckpointError, ValueError) as exc:
        _fail(str(exc), code=1)


@cli.command()
@click.option("--policy", default="latest", show_default=True, help="policy id or 'latest'")
@db_option
@click.option("--fixed-point", "fixed_points", multiple=True, metavar="XDOT,Y",
              help="validation fixed point (repeatable; default (3.5,1.3) (2,1.7) (7,1.3))")
@click.option("--grid", default="11x41", show_default=True, metavar="LxA")
@click.option("--steps", type=int, default=10, show_default=True, help="further steps on the same fixed point")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), help="write the Fig. 5 histogram (PNG)")
@click.option("--json", "as_json", is_flag=True)
def validate(policy, db_url, fixed_points, grid, steps, plot_path, as_json) -> None:
    """One step (and further steps) from the grid of initial conditions with the policy's controls."""
    from workers.validate import DEFAULT_VALIDATION_POINTS, plot_fig5, policy_controller, validate_controller

    store = _open_store(db_url)
    pol = _load_policy_or_fail(store, policy)
    fps = [_parse_pair(t, "--fixed-point") for t in fixed_points] or list(DEFAULT_VALIDATION_POINTS)
    g = _parse_grid(grid)
    if steps < 0:
        _fail("--steps must be >= 0")
    results = [validate_controller(policy_controller(pol), fp, grid=g, steps=steps) for fp in fps]
    if plot_path:
        plot_fig5(results, plot_path, title=f"policy {pol.policy_id}: V(x_k+1) after one step")
        click.echo(f"wrote {plot_path}", err=True)
    if as_json:
        _echo_json({"policy_id": pol.policy_id, "results": [r.as_dict() for r in results]})
        return
    _print_validation([r.as_dict() for r in results], f"policy {pol.policy_id}: V(x_k+1) after one step, % per bin")


PREDICT_IN = ("fixed_xdot", "fixed_y", "xdot", "y")


@cli.command()
@click.option("--policy", default="latest", show_default=True)
@db_option
@click.option("--input", "input_path", required=True, type=click.Path(dir_okay=False), help="CSV: fixed_xdot,fixed_y,xdot,y")
@click.option("--output", "output_path", type=click.Path(dir_okay=False), help="CSV to write (default: stdout)")
def predict(policy, db_url, input_path, output_path) -> None:
    """The policy's control (theta, p_c, p_r) for each row of a CSV file."""
    try:
        data = read_numeric_csv(input_path, PREDICT_IN)
    except CsvInputError as exc:
        _fail(str(exc))
    store = _open_store(db_url)
    pol = _load_policy_or_fail(store, policy)
    u = pol(data[:, :2], data[:, 2:])
    header = (*PREDICT_IN, "theta", "p_c", "p_r")
    rows = ((*data[i], *u[i]) for i in range(len(data)))
    _emit_csv(output_path, header, rows, f": {len(data)} rows")


@cli.group()
def policies() -> None:
    """Trained policies in the store."""


@policies.command("list")
@db_option
@click.option("--json", "as_json", is_flag=True)
def policies_list(db_url, as_json) -> None:
    from db.store import isoformat

    rows = _open_store(db_url).list_policies()
    if as_json:
        _echo_json([{"id": r["id"], "created_at": isoformat(r["created_at"]), "sha256": r["sha256"],
                     "n_rows": r["n_rows"], "job_id": r["job_id"], "path": r["path"], "valid": r["valid"],
                     "trained_on": r["meta"].get("trained_on"), "validation": r["meta"].get("validation")}
                    for r in rows])
        return
    from rich.table import Table

    t = Table(title=f"policies ({len(rows)})")
    for c in ("id", "created", "rows", "trained on jobs", "< 0.1 per validation point", "sha256", "valid"):
        t.add_column(c)
    for r in rows:
        val = " ".join(f"{100 * v['below_0_1']:.0f}%" for v in r["meta"].get("validation", []))
        t.add_row(str(r["id"]), r["created_at"].strftime("%Y-%m-%d %H:%M:%S"), str(r["n_rows"]),
                  str(r["meta"].get("trained_on", {}).get("job_ids")), val, r["sha256"][:12], str(r["valid"]))
    _console().print(t)


# --------------------------------------------------------------------------- planning and the service
@cli.command()
@click.option("--from", "start", required=True, metavar="XDOT,Y", help="start apex state")
@click.option("--to", "goal", required=True, metavar="XDOT,Y", help="goal apex state")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--max-nodes", type=click.IntRange(1, 10000), default=1000, show_default=True, help="N_p")
@click.option("--planner", type=click.Choice(["rrt", "rrt-goal"]), default="rrt-goal", show_default=True)
@click.option("--policy", default="latest", show_default=True)
@db_option
@click.option("--no-verify", is_flag=True, help="skip the re-simulation with the reference path")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), help="draw the plan (PNG), like Fig. 6/7")
@click.option("--json", "as_json", is_flag=True)
def plan(start, goal, seed, max_nodes, planner, policy, db_url, no_verify, plot_path, as_json) -> None:
    """Plan a gait transition without a server (RRT of the paper's Algorithm 1 on the latest policy)."""
    from service.planning.rrt import PlannerConfig, RRTPlanner, verify_plan
    from service.planning.termination import Termination

    s, g = _parse_pair(start, "--from"), _parse_pair(goal, "--to")
    store = _open_store(db_url)
    pol = _load_policy_or_fail(store, policy)
    planner_ = RRTPlanner(pol, config=PlannerConfig(planner=planner))
    res = planner_.plan(s, g, seed=seed, termination=Termination(max_nodes=max_nodes), include_tree=bool(plot_path))
    if res["status"] in ("invalid_start", "invalid_goal"):
        _fail(f"{res['status']}: {res['message']}")
    if res["found"] and not no_verify:
        res["verification"] = verify_plan(res, s, g)
    req = {"start": list(s), "goal": list(g), "seed": seed, "max_nodes": max_nodes, "planner": planner}
    res["id"] = store.add_plan(request=req, result=res, policy_id=pol.policy_id)
    if plot_path:
        from service.planning.figure import plan_figure_png

        with open(plot_path, "wb") as f:
            f.write(plan_figure_png(req, res))
        click.echo(f"wrote {plot_path}", err=True)
    if as_json:
        res.pop("tree", None)
        _echo_json(res)
        return
    from rich.table import Table

    t = Table(title=f"plan {res['id']}: ({s[0]:g}, {s[1]:g}) -> ({g[0]:g}, {g[1]:g}): {res['status']}, "
                    f"{res['n_steps']} steps, tree {res['tree_size']}, {res['elapsed_ms']:.1f} ms, policy {pol.policy_id}")
    for c in ("step", "state", "fixed point", "θ", "P_c", "P_r", "next state", "V next", "V goal"):
        t.add_column(c, justify="right")
    for i, st in enumerate(res["steps"], 1):
        t.add_row(str(i), "({:.3f}, {:.3f})".format(*st["state"]), "({:.3f}, {:.3f})".format(*st["fixed_point"]),
                  f"{st['control'][0]:.4f}", f"{st['control'][1]:.0f}", f"{st['control'][2]:.0f}",
                  "({:.3f}, {:.3f})".format(*st["next_state"]), f"{st['v_next']:.4f}", f"{st['v_goal']:.4f}")
    _console().print(t)
    if "verification" in res:
        v = res["verification"]
        click.echo(f"reference re-simulation: {'verified' if v['verified'] else 'NOT verified'} "
                   f"(final V to the goal {v.get('v_goal', float('nan')):.4f}, largest deviation "
                   f"{v.get('max_deviation', float('nan')):.1e})")
    if not res["found"] and res["closest"]:
        click.echo(f"closest node {res['closest']['state']} at V = {res['closest']['v_goal']:.3f} from the goal")


@cli.command()
@click.option("--seeds", type=int, default=10, show_default=True, help="seeds 0..N-1 per scenario")
@click.option("--planner", "planners", type=click.Choice(["rrt", "rrt-goal"]), multiple=True,
              help="planner(s) to run (default both)")
@click.option("--policy", default="latest", show_default=True)
@db_option
@click.option("--json", "as_json", is_flag=True)
def scenarios(seeds, planners, policy, db_url, as_json) -> None:
    """The paper's four planning scenarios (Fig. 6, 7): found, verified, steps next to the paper's."""
    from service.planning.scenarios import run_scenarios

    store = _open_store(db_url)
    pol = _load_policy_or_fail(store, policy)
    rows = run_scenarios(pol, planners=planners or ("rrt", "rrt-goal"), seeds=range(seeds))
    if as_json:
        _echo_json({"policy_id": pol.policy_id, "scenarios": rows})
        return
    from rich.table import Table

    t = Table(title=f"the paper's scenarios, seeds 0-{seeds - 1}, N_p = 1000, policy {pol.policy_id} "
                    "(verified = re-simulated with the reference path)")
    for c in ("planner", "start", "goal", "found", "verified", "steps: median (range)", "paper's steps", "median ms"):
        t.add_column(c, justify="right")
    for r in rows:
        steps = f"{r['median_steps']:g} ({r['min_steps']}-{r['max_steps']})" if r["median_steps"] is not None else "-"
        t.add_row(r["planner"], "({:g}, {:g})".format(*r["start"]), "({:g}, {:g})".format(*r["goal"]),
                  f"{r['found']}/{r['n']}", f"{r['verified']}/{r['n']}", steps, str(r["paper_steps"]),
                  f"{r['median_ms']:.1f}")
    _console().print(t)


@cli.command()
@click.option("--host", default="127.0.0.1", show_default=True)
@click.option("--port", type=int, default=8000, show_default=True)
@db_option
def serve(host, port, db_url) -> None:
    """Start the REST API (FastAPI under uvicorn); OpenAPI docs at /docs."""
    import uvicorn

    from service.api.app import create_app
    from service.settings import Settings

    settings = Settings(**({"database_url": db_url} if db_url else {}))
    uvicorn.run(create_app(settings), host=host, port=port, log_level="info")


def main() -> None:
    cli()


if __name__ == "__main__":
    main()
