"""`hopper terrains list|presets|show|add|delete`, and what `hopper plan --terrain` reads and prints (a terrain
reference, the start [X, xdot, Y], the footholds per step)."""

from __future__ import annotations

import json
import math
import re

import click

from service.cli.common import build, cli_advice, db_option, flag_named, json_option, open_ctx
from service.cli.render import echo_budget, echo_json, table, timing, when
from service.usecases import terrain_presets, terrains
from service.usecases.errors import Conflict, InvalidRequest
from service.usecases.fields import PageQuery
from workers.model import terrain_courses
from workers.model.course_options import described


def _json_file(path: str, flag: str):
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except OSError as exc:
        raise InvalidRequest(f"{flag}: cannot read {path}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise InvalidRequest(f"{flag}: {path} is not JSON: {exc}") from None


#: The keys a terrain file may hold: `plan --terrain` sends the terrain inline (a name is no inline terrain's);
#: `terrains add` takes POST /terrains's body, a name among them.
PLAN_FILE_KEYS = ("segments", "description")
ADD_FILE_KEYS = ("segments", "name", "description")


def terrain_file(path: str, flag: str, accepted: tuple[str, ...]) -> dict:
    """A terrain file's body: {"segments": [...], ...} holding the accepted keys only, or the bare list of segments
    (kept on purpose: the shortest file there is). A key not accepted is refused naming it: any other key was
    dropped silently (a misspelt "nmae", a generator's "gap"), the terrain stored or planned on without it."""
    body = _json_file(path, flag)
    if isinstance(body, list):
        return {"segments": body}
    keys = ", ".join(f'"{k}"' for k in accepted)
    if not isinstance(body, dict):
        raise InvalidRequest(f"{flag}: {path} must hold an object of {keys} or a bare list of segments")
    unknown = [k for k in body if k not in accepted]
    if unknown:
        raise InvalidRequest(f"{flag}: {path} holds {'keys' if len(unknown) > 1 else 'a key'} "
                             f"{', '.join(repr(k) for k in unknown)} it does not take; the keys: {keys} (or a bare "
                             "list of segments)")
    if "segments" not in body:
        raise InvalidRequest(f"{flag}: {path} holds no \"segments\" (the keys: {keys}, or a bare list of segments)")
    return body


def terrain_ref(text: str | None, flag: str = "--terrain"):
    """A terrain reference from the flag: a stored terrain's id (digits), a file of JSON ({"segments": [...]} with
    a "description" or not, or the list of segments alone), else a name (a preset's or a stored terrain's)."""
    if text is None:
        return None
    if text.isdigit():
        return int(text)
    if text.endswith(".json") or "/" in text:
        return terrain_file(text, flag, PLAN_FILE_KEYS)
    return text


def parse_apex(text: str, flag: str) -> tuple[float, float, float]:
    """X,XDOT,Y: a start on a terrain."""
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise InvalidRequest(f"{flag} must be three numbers X,XDOT,Y on a terrain, got {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise InvalidRequest(f"{flag} must be finite, got {text!r}")
    return values


def print_terrain_plan(p) -> None:
    """A terrain plan's steps: each apex [X, xdot, Y], the control, the foothold [x, h] and the next apex."""
    s, g = p.request["start"], p.request["goal"]
    where = f" beyond X = {p.goal_x:g}" if p.goal_x is not None else ""
    energy = f", {p.energy_j / 1000:.2f} kJ over {p.distance_m:.2f} m" if p.energy_j is not None else ""
    table(f"plan {p.id} on terrain {p.terrain_id}{' ' + p.terrain if p.terrain else ''}: ({s[0]:g}, {s[1]:g}, "
          f"{s[2]:g}) -> ({g[0]:g}, {g[1]:g}){where}: {p.status}, {p.n_steps} steps{energy}, tree {p.tree_size}, "
          f"{timing(p)}",
          ("step", "apex X, xdot, Y", "θ", "P_c", "P_r", "foothold x, h", "next apex", "relative next", "V next",
           "V goal"),
          [(i, "({:.3f}, {:.3f}, {:.3f})".format(*st.state), f"{st.control[0]:.4f}", f"{st.control[1]:.0f}",
            f"{st.control[2]:.0f}", "({:.3f}, {:.3f})".format(*st.foothold),
            "({:.3f}, {:.3f}, {:.3f})".format(*st.next_state), "({:.3f}, {:.3f})".format(*st.next_relative),
            f"{st.v_next:.4f}", f"{st.v_goal:.4f}") for i, st in enumerate(p.steps, 1)])
    if p.verification is not None:
        v = p.verification
        click.echo(f"reference re-simulation on the terrain: {'verified' if v.verified else 'NOT verified'}"
                   + (f" (largest deviation {v.max_deviation:.1e})" if v.verified else f" ({v.reason})"))
    if not p.found and p.closest:
        c = p.closest
        click.echo(f"{p.message}: closest node ({c.state[0]:.3f}, {c.state[1]:.3f}, {c.state[2]:.3f}) at "
                   f"V = {c.v_goal:.3f} from the goal gait, {c.n_steps} steps"
                   + (f", {c.short_of_goal_x:.2f} m short of --goal-x {p.goal_x:g}" if c.short_of_goal_x else ""))
    echo_budget(p)
    if p.advice:
        click.echo(f"advice: {cli_advice(p.advice)}")


def _print_terrain(t: terrains.TerrainView) -> None:
    rows = [("id", t.id), ("name", t.name or "-"), ("segments", t.n_segments),
            ("x range", "[{:g}, {:g}] m".format(*t.x_range)), ("heights", "[{:g}, {:g}] m".format(*t.height_range)),
            ("gaps", t.gaps), ("generated", f"{t.kind} {t.options}" if t.kind else "-"), ("created", when(t.created_at)),
            ("description", t.description or "-")]
    if t.usage is not None:
        rows.append(("used by", ", ".join(f"{n} {k}" for k, n in t.usage.items()) or "nothing yet"))
    table(f"terrain {t.id}", ("", ""), rows, justify="left")


def _option_value(text: str):
    """A course option from KEY=VALUE: a whole number, a number, else the text (direction=up)."""
    if re.fullmatch(r"[-+]?[0-9]+", text):
        return int(text)
    try:
        return float(text)
    except ValueError:
        return text


def _id_or_name(text: str) -> int | str:
    return int(text) if text.isdigit() and len(text) <= 10 else text  # (a longer number: no id, a name not found)


def register(cli: click.Group) -> None:
    @cli.group("terrains", short_help="The terrains plans run on: list, presets, show, add, delete.")
    def terrains_group() -> None:
        """The ground plans and executions run on: flat, the presets used so far, those sent or added."""

    @terrains_group.command("list", short_help="List the stored terrains.")
    @click.option("--limit", type=int, help="at most N (default 100)")
    @click.option("--offset", type=int, help="skip the first N (default 0)")
    @db_option
    @json_option
    def terrains_list(limit, offset, db_url, as_json) -> None:
        query = build(PageQuery, {"limit": "--limit", "offset": "--offset"}, limit=limit, offset=offset)
        page = terrains.list_terrains(open_ctx(db_url), query)
        if as_json:
            return echo_json(page)
        shown = f"{len(page.items)} of {page.total}" if len(page.items) < page.total else f"{page.total}"
        table(f"terrains ({shown}; presets: {', '.join(terrain_courses.PRESETS)})",
              ("id", "name", "segments", "x range", "heights", "gaps", "description"),
              [(t.id, t.name or "-", t.n_segments, "[{:g}, {:g}]".format(*t.x_range),
                "[{:g}, {:g}]".format(*t.height_range), t.gaps, t.description or "") for t in page.items],
              wrap=("description",))  # whole: a trial's were cut at 50 characters

    @terrains_group.command("presets", short_help="The presets: kind, parameters, description.")
    @json_option
    def terrains_presets(as_json) -> None:
        """The presets a plan takes by name (--terrain NAME): each one's kind, every parameter it is built with and
        its ground. Stored on first use, then in `hopper terrains list`."""
        presets = terrain_presets.list_presets()
        if as_json:
            return echo_json(presets)
        table("terrain presets (plan on one by its name: hopper plan --terrain NAME)",
              ("name", "kind", "parameters", "segments", "x range", "heights", "gaps", "description"),
              [(p.name, p.kind, " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                         for k, v in p.parameters.items()) or "-",
                p.n_segments, "[{:g}, {:g}]".format(*p.x_range), "[{:g}, {:g}]".format(*p.height_range), p.gaps,
                p.description) for p in presets], justify="left", wrap=("parameters", "description"))

    @terrains_group.command("show", short_help="One terrain, and what ran on it.")
    @click.argument("terrain", metavar="ID|NAME")
    @db_option
    @json_option
    def terrains_show(terrain, db_url, as_json) -> None:
        t = terrains.show_terrain(open_ctx(db_url), _id_or_name(terrain))
        return echo_json(t) if as_json else _print_terrain(t)

    @terrains_group.command("delete", short_help="Delete a terrain nothing ran on.")
    @click.argument("terrain", metavar="ID|NAME")
    @db_option
    @json_option
    def terrains_delete(terrain, db_url, as_json) -> None:
        """Delete a stored terrain no plan or execution ran on (refused naming those that did; flat never)."""
        d = terrains.delete_terrain(open_ctx(db_url), _id_or_name(terrain))
        return echo_json(d) if as_json else click.echo(f"terrain {d.id}{' ' + d.name if d.name else ''} deleted")

    @terrains_group.command("add", short_help="Store a terrain: a file of segments or a generated course.",
                            help="Store a terrain: the segments of a file or a generated course. Each kind's options "
                                 "and their ranges (m; the ground a leg of l0 = 1 m meets, exit 2 naming one beyond "
                                 "them): " + "; ".join(f"{k}: {described(k)}" for k in terrain_courses.KINDS) + ".")
    @click.option("--file", "path", metavar="FILE.json", help="{\"segments\": [[x_start, x_end, height], ...]} with "
                  "\"name\" and \"description\" or not (no other key), or the bare list of segments")
    @click.option("--generate", "kind", metavar="KIND", help=f"a course: {', '.join(terrain_courses.KINDS)}")
    @click.option("--seed", type=int, help="the course's seed (default 0)")
    @click.option("--option", "options", multiple=True, metavar="KEY=VALUE", help="the course's options, e.g. gap=0.2 "
                  "(their ranges: above; their defaults: hopper terrains presets)")
    @click.option("--name", help="a unique name (default: the file's \"name\", else none)")
    @click.option("--description", help="what it is (default: the file's \"description\")")
    @db_option
    @json_option
    def terrains_add(path, kind, seed, options, name, description, db_url, as_json) -> None:
        # said by their flags before the file is read (the use case's message names the REST fields)
        if path is not None and kind is not None:
            raise InvalidRequest("give --file or --generate, not both")
        if path is None and kind is None:
            raise InvalidRequest("give --file FILE.json or --generate KIND")
        segments = None
        if path is not None:
            body = terrain_file(path, "--file", ADD_FILE_KEYS)
            segments = body["segments"]
            name = body.get("name") if name is None else name  # flags over the file's, as `robots add --file`
            description = body.get("description") if description is None else description
        opts = {}
        for o in options:
            key, sep, value = o.partition("=")
            if not sep:
                raise InvalidRequest(f"--option must be KEY=VALUE, got {o!r}")
            opts[key] = _option_value(value)
        generate = None if kind is None else {"kind": kind, "seed": seed or 0, "options": opts}
        req = build(terrains.TerrainRequest, {"segments": "--file", "generate": "--generate", "name": "--name"},
                    name=name, segments=segments, generate=generate, description=description)
        try:
            t = terrains.add_terrain(open_ctx(db_url), req)
        except (InvalidRequest, Conflict) as exc:  # the use case's messages name REST fields and routes: say the flags
            raise type(exc)(flag_named(str(exc), {"name": "--name"})) from None
        return echo_json(t) if as_json else _print_terrain(t)
