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
    if output_path:
        with open(output_path, "w", newline="") as f:
            write_csv(f, header, rows)
        click.echo(f"wrote {len(batch)} rows ({int(batch.ok.sum())} ok) to {output_path}", err=True)
    else:
        write_csv(sys.stdout, header, rows)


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
    from rich.console import Console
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
    Console().print(table)


def main() -> None:
    cli()


if __name__ == "__main__":
    main()
