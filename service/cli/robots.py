"""`hopper robots list|show|add`: the robots everything is computed for (the paper's hopper is `paper`)."""

from __future__ import annotations

import json

import click

from service.cli.common import build, db_option, json_option, open_ctx
from service.cli.render import echo_json, table, when
from service.usecases import robots
from service.usecases.errors import InvalidRequest
from workers.model.robot import PRESETS

#: RobotRequest fields by the flag that sets them (a bad value is reported by its flag).
ROBOT_FLAGS = {"name": "--name", "theta": "--theta", "p_c_max": "--p-c-max", "p_r_max": "--p-r-max", "s1": "--s1",
               "s2": "--s2", "xdot_range": "--xdot", "y_range": "--y", "preset": "--preset",
               "scale_from": "--scale-from", "lam": "--lam", "mu": "--mu", "params": "--m/--g/--l0/--k/--eps/--t-max"}


#: The flag of each field a robot's check may name (params.m: --m, ...).
FIELD_FLAGS = {**{k: v for k, v in ROBOT_FLAGS.items() if k != "params"},
               **{f"params.{k}": f"--{k.replace('_', '-')}" for k in ("m", "g", "l0", "k", "eps", "t_max")}}


def robot_option(f):
    """--robot NAME on every command that computes or reads rows that belong to a robot."""
    return click.option("--robot", default=robots.DEFAULT_ROBOT, show_default=True, metavar="NAME",
                        help="the robot (`hopper robots list`)")(f)


def robot_filter_option(f):
    """--robot NAME on a listing: only that robot's rows (default: every robot's)."""
    return click.option("--robot", default=None, metavar="NAME", help="only this robot's rows (default: all)")(f)


def _request_of_file(path: str) -> dict:
    try:
        with open(path, encoding="utf-8") as fh:
            spec = json.load(fh)
    except OSError as exc:
        raise InvalidRequest(f"--file: cannot read {path}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise InvalidRequest(f"--file: {path} is not JSON: {exc}") from None
    if not isinstance(spec, dict):
        raise InvalidRequest(f"--file: {path} must hold a JSON object (a robot's fields), got {type(spec).__name__}")
    return spec


def print_robot(r: robots.RobotView) -> None:
    p = r.params
    rows = [("name", r.name), ("id", r.id), ("mass m", f"{p['m']:g} kg"), ("gravity g", f"{p['g']:g} m/s^2"),
            ("leg length l0", f"{p['l0']:g} m"), ("stiffness k", f"{p['k']:g} N/m"), ("smoothing eps", f"{p['eps']:g} W"),
            ("stance limit t_max", f"{p['t_max']:g} s"), ("foot angle", "[{:g}, {:g}] rad".format(*r.theta)),
            ("P_c, P_r at most", f"{r.p_c_max:g} N, {r.p_r_max:g} N"),
            ("ROA semi-axes s1, s2", f"{r.s1:g} m/s, {r.s2:g} m"),
            ("planning box", "xdot [{:g}, {:g}] m/s, y [{:g}, {:g}] m".format(*r.xdot_range, *r.y_range)),
            ("time unit sqrt(l0/g)", f"{r.time_unit:.6g} s"), ("force unit 1.25 m g", f"{r.force_unit:g} N"),
            ("created", when(r.created_at)), ("description", r.description or "-")]
    if r.usage is not None:
        rows.append(("used by", ", ".join(f"{n} {t}" for t, n in r.usage.items() if n) or "nothing yet"))
    table(f"robot {r.name}", ("", ""), rows, justify="left")


def register(cli: click.Group) -> None:
    @cli.group("robots", short_help="The robots: list, show, add (everything computed belongs to one).")
    def robots_group() -> None:
        """The robots everything is computed for: the paper's hopper `paper`, and those you add."""

    @robots_group.command("list", short_help="List the stored robots.")
    @db_option
    @json_option
    def robots_list(db_url, as_json) -> None:
        items = robots.list_robots(open_ctx(db_url))
        if as_json:
            return echo_json(items)
        table(f"robots ({len(items)})", ("id", "name", "m kg", "l0 m", "k N/m", "P max N", "box xdot", "box y",
                                         "description"),
              [(r.id, r.name, f"{r.params['m']:g}", f"{r.params['l0']:g}", f"{r.params['k']:g}", f"{r.p_c_max:g}",
                "[{:g}, {:g}]".format(*r.xdot_range), "[{:g}, {:g}]".format(*r.y_range), (r.description or "")[:50])
               for r in items], justify="left")

    @robots_group.command("show", short_help="Show one robot and what uses it.")
    @click.argument("name")
    @db_option
    @json_option
    def robots_show(name, db_url, as_json) -> None:
        r = robots.show_robot(open_ctx(db_url), name)
        if as_json:
            return echo_json(r)
        print_robot(r)

    @robots_group.command("delete", short_help="Delete a robot no row uses.")
    @click.argument("name")
    @db_option
    def robots_delete(name, db_url) -> None:
        """Delete a robot added by mistake: refused (exit 1) when rows use it, and for `paper`."""
        robots.delete_robot(open_ctx(db_url), name)
        click.echo(f"robot {name} deleted")

    @robots_group.command("add", short_help="Add a robot: from a JSON file, flags, a preset or by scaling one.")
    @click.option("--file", "file_path", metavar="PATH", help="a JSON object of the robot's fields (GET /robots/NAME's "
                  "shape: name, params {m, g, l0, k, eps, t_max}, theta, p_c_max, ...); flags override it")
    @click.option("--preset", type=click.Choice(list(PRESETS)), help="a preset robot (`small`: the paper's scaled by "
                  "lam 0.5, mu 0.125)")
    @click.option("--scale-from", metavar="NAME", help="the dynamically similar image of a stored robot (with --lam, "
                  "--mu, --name)")
    @click.option("--lam", type=float, help="with --scale-from: the length scale")
    @click.option("--mu", type=float, help="with --scale-from: the mass scale")
    @click.option("--name", help="the new robot's name (1-40 of a-z, 0-9, '-', '_')")
    @click.option("--m", type=float, help="mass (kg)")
    @click.option("--g", type=float, help="gravity (m/s^2)")
    @click.option("--l0", type=float, help="leg length (m)")
    @click.option("--k", type=float, help="leg stiffness (N/m)")
    @click.option("--eps", type=float, help="smoothing of the energy integrand (W)")
    @click.option("--t-max", type=float, help="stance time limit (s)")
    @click.option("--theta", type=(float, float), metavar="LO HI", help="foot angle bounds (rad)")
    @click.option("--p-c-max", type=float, help="largest compression force (N)")
    @click.option("--p-r-max", type=float, help="largest restitution force (N)")
    @click.option("--s1", type=float, help="ROA speed semi-axis (m/s)")
    @click.option("--s2", type=float, help="ROA height semi-axis (m)")
    @click.option("--xdot", type=(float, float), metavar="LO HI", help="planning box: apex speeds (m/s)")
    @click.option("--y", type=(float, float), metavar="LO HI", help="planning box: apex heights (m), LO >= l0")
    @click.option("--description", help="what the robot is")
    @db_option
    @json_option
    def robots_add(file_path, preset, scale_from, lam, mu, name, m, g, l0, k, eps, t_max, theta, p_c_max, p_r_max,
                   s1, s2, xdot, y, description, db_url, as_json) -> None:
        """Add a robot (absent fields are the paper's). A robot is never changed once stored: add a new one."""
        body = _request_of_file(file_path) if file_path else {}
        params = {**(body.pop("params", None) or {}),
                  **{k_: v for k_, v in (("m", m), ("g", g), ("l0", l0), ("k", k), ("eps", eps), ("t_max", t_max))
                     if v is not None}}
        flags = {"preset": preset, "scale_from": scale_from, "lam": lam, "mu": mu, "name": name, "theta": theta,
                 "p_c_max": p_c_max, "p_r_max": p_r_max, "s1": s1, "s2": s2, "xdot_range": xdot, "y_range": y,
                 "description": description}
        body.update({k_: v for k_, v in flags.items() if v is not None})
        if params:
            body["params"] = params
        req = build(robots.RobotRequest, ROBOT_FLAGS, **body)
        try:
            r = robots.add_robot(open_ctx(db_url), req)
        except InvalidRequest as exc:  # "y_range: ..." said by the flag that set it ("--y (y_range): ...")
            field, _, rest = str(exc).partition(": ")
            flag = FIELD_FLAGS.get(field)
            raise InvalidRequest(f"{flag} ({field}): {rest}" if flag and rest else str(exc)) from None
        if as_json:
            return echo_json(r)
        click.echo(f"robot {r.name} added (id {r.id})")
        print_robot(r)
