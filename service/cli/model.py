"""`hopper simulate`, `hopper limit-cycle`: the model on its own."""

from __future__ import annotations

import click

from service.cli.common import db_option, json_option, open_ctx, output_option
from service.cli.robots import robot_option
from service.cli.render import echo_json, emit_csv, table
from service.csvio import CsvInputError, read_numeric_csv
from service.usecases import model
from service.usecases.errors import InvalidRequest

SIM_IN = ("xdot", "y", "theta", "p_c", "p_r")


def robot_named(name: str, db_url: str | None):
    """The robot --robot names: the paper's without opening the store (these commands need none), else the stored one."""
    from workers.model.robot import PAPER

    if name == PAPER.name:
        return PAPER
    from service.usecases.robots import require_robot

    return require_robot(open_ctx(db_url), name)[1]


def register(cli: click.Group) -> None:
    @cli.command(short_help='Simulate one apex-to-apex step per row of a CSV file.')
    @click.option("--input", "input_path", required=True, type=click.Path(dir_okay=False),
                  help="CSV with columns xdot,y,theta,p_c,p_r")
    @output_option("--output", "output_path", help="CSV to write (default: stdout)")
    @click.option("--reference", is_flag=True, help="use the accurate solve_ivp path instead of the fast one")
    @robot_option
    @db_option
    def simulate(input_path: str, output_path: str | None, reference: bool, robot: str, db_url) -> None:
        """One apex-to-apex step for each row of a CSV file."""
        try:
            data = read_numeric_csv(input_path, SIM_IN)
        except CsvInputError as exc:
            raise InvalidRequest(str(exc)) from None
        batch = model.simulate(data[:, :2], data[:, 2:], reference=reference, robot=robot_named(robot, db_url))
        reasons = batch.reasons()
        rows = ((*data[i], batch.next_states[i, 0], batch.next_states[i, 1], batch.mcot[i], bool(batch.ok[i]),
                 reasons[i]) for i in range(len(batch)))
        header = (*SIM_IN, "next_xdot", "next_y", "mcot", "ok", "reason")
        emit_csv(output_path, header, rows, f": {len(batch)} rows, {int(batch.ok.sum())} ok")

    @cli.command("limit-cycle", short_help='Find the limit cycle through an apex state.')
    @click.argument("xdot", type=float, required=False)
    @click.argument("y", type=float, required=False)
    @click.option("--paper", is_flag=True, help="the paper's 7 limit cycles, next to the paper's theta*")
    @robot_option
    @db_option
    @json_option
    def limit_cycle(xdot: float | None, y: float | None, paper: bool, robot: str, db_url, as_json: bool) -> None:
        """theta* (P_c = P_r = 0) of the limit cycle through the apex state (XDOT, Y), and its MCOT."""
        if paper:
            rows = model.paper_limit_cycles()
            if as_json:
                return echo_json(rows)
            return table("The paper's 7 limit cycles (P_c = P_r = 0)",
                         ("fixed point", "θ* (ours)", "θ* (paper)", "difference", "MCOT", "one-step error"),
                         [(f"({r.xdot:g}, {r.y:g})", f"{r.theta_star:.12f}", f"{r.paper_theta_star:.12f}",
                           f"{r.difference:+.1e}", f"{r.mcot:.6f}", f"{r.one_step_error:.1e}") for r in rows])
        if xdot is None or y is None:
            raise InvalidRequest("give XDOT and Y (or --paper)")
        lc = model.limit_cycle(xdot, y, robot_named(robot, db_url))
        if as_json:
            return echo_json(lc)
        click.echo(f"fixed point ({lc.xdot:g}, {lc.y:g}): theta* = {lc.theta_star:.15f} rad, MCOT = {lc.mcot:.9f}, "
                   f"one-step error {lc.one_step_error:.1e}")
