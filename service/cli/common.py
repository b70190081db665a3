"""What every command shares: flags into Settings and request models, one-line errors, exit statuses.

Exit status 2: bad input (nothing was started); 1: the work failed; 130: interrupted.
"""

from __future__ import annotations

import math
import os
import re
import sys
from functools import wraps

import click
from pydantic import ValidationError

from service.usecases.errors import InvalidRequest, UseCaseError, translate

#: Settings fields a flag sets, by flag (so that a bad value is reported by its flag).
SETTING_FLAGS = {"database_url": "--db", "ray_num_cpus": "--workers", "ray_address": "--ray-address",
                 "checkpoint_dir": "--checkpoint-dir"}


def fail(message: str, code: int) -> None:
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


def describe_validation(exc: ValidationError, flags: dict[str, str] | None = None, env: bool = False) -> str:
    """The first error of a pydantic ValidationError as one line, named by the flag that set it."""
    errors = exc.errors()
    e = errors[0]
    loc = [str(p) for p in e["loc"] if not isinstance(p, int)]
    field = loc[0] if loc else ""
    flags = flags or {}
    if field in flags:
        name = flags[field]
    elif env and field:
        name = f"HOPPER_{field.upper()}"
    else:
        name = "--" + field.replace("_", "-") if field else "input"
    msg = e["msg"].removeprefix("Value error, ")
    msg = msg if field else flag_named(msg, flags)  # a whole-request check's message names its field first
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{name}: {msg}{more}" if field else f"{msg}{more}"


#: A field a use case's text names as the REST body spells it: "key", or "key": VALUE (true, a "string", a number).
QUOTED_FIELD = re.compile(r'"(\w+)"(?:: (true|"[^"]*"|-?[0-9][0-9.]*)(?=[\s,.;)]|$))?')


def flag_named(msg: str, flags: dict[str, str]) -> str:
    """A use case's message with its leading field (start: ..., goal_x: ...), the fields it quotes ("margin": true,
    "funnels": "assumed") and the routes it points to named as the CLI's flags (--margin, --funnels assumed) and
    commands."""
    head, sep, rest = msg.partition(": ")
    if sep and head in flags:
        msg = f"{flags[head]}: {rest}"

    def named(m: re.Match) -> str:
        flag, value = flags.get(m[1]), m[2]
        if flag is None:
            return m[0]
        return flag if value in (None, "true") else f"{flag} {value.strip(chr(34))}"

    msg = QUOTED_FIELD.sub(named, msg)
    return msg.replace("GET /terrains/{id}", "hopper terrains show").replace("GET /terrains", "hopper terrains list")


#: The request fields a plan's advice names (stored, and answered by REST, as the body spells them): `hopper plan`'s.
ADVICE_FLAGS = {"margin": "--margin", "clearance": "--clearance", "funnels": "--funnels", "planner": "--planner",
                "objective": "--objective", "max_step_v": "--max-step-v", "goal_x": "--goal-x",
                "time_budget_ms": "--time-budget-ms", "max_nodes": "--max-nodes"}


def cli_advice(text: str) -> str:
    """A plan's or an execution's advice as the CLI shows it: its fields named as the flags (a trial's user was told
    to plan with "margin": true, a REST field)."""
    return flag_named(text, ADVICE_FLAGS)


def build(model, flags: dict[str, str] | None = None, **values):
    """A use-case request model from flag values (None: not given, the model's default)."""
    try:
        return model(**{k: v for k, v in values.items() if v is not None})
    except ValidationError as exc:
        raise InvalidRequest(describe_validation(exc, flags)) from None


def settings_from(**flags):
    """Settings from the environment, with the flags the user gave taking precedence."""
    from service.settings import load_settings

    try:
        return load_settings(**flags)
    except ValidationError as exc:
        given = {k for k, v in flags.items() if v is not None}
        raise InvalidRequest(describe_validation(exc, {k: v for k, v in SETTING_FLAGS.items() if k in given},
                                                 env=True)) from None


def open_ctx(db_url: str | None, **flags):
    """A use-case context on --db (else HOPPER_DATABASE_URL, else sqlite:///hopper.db)."""
    from service.usecases.context import open_context

    return open_context(settings_from(database_url=db_url, **flags))


def db_option(f):
    return click.option("--db", "db_url", metavar="URL", default=None,
                        help="database URL (default: $HOPPER_DATABASE_URL or sqlite:///hopper.db)")(f)


def json_option(f):
    return click.option("--json", "as_json", is_flag=True, help="print JSON")(f)


def policy_option(f):
    return click.option("--policy", default="latest", show_default=True, help="policy id or 'latest'")(f)


def policy_ref(text: str) -> int | None:
    """--policy: None for the latest, else a positive id."""
    if text == "latest":
        return None
    try:
        pid = int(text)
    except ValueError:
        raise InvalidRequest(f"--policy must be a policy id or 'latest', got {text!r}") from None
    if pid < 1:
        raise InvalidRequest(f"--policy must be a policy id (>= 1) or 'latest', got {text!r}")
    return pid


def parse_pair(text: str, flag: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        a, b = (float(p) for p in parts)
    except ValueError:
        raise InvalidRequest(f"{flag} must be two numbers XDOT,Y, got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InvalidRequest(f"{flag} must be finite, got {text!r}")
    return (a, b)


def parse_grid(text: str, flag: str = "--grid") -> tuple[int, int]:
    try:
        a, b = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise InvalidRequest(f"{flag} must look like 5x21 (levels x angles), got {text!r}") from None
    return a, b


def parse_numbers(text: str, flag: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise InvalidRequest(f"{flag} must be numbers separated by commas, got {text!r}") from None


def check_output(ctx, param, value):
    """A file the command will write: its folder must exist and be writable, checked before any work."""
    if value is None:
        return None
    folder = os.path.dirname(os.path.abspath(value))
    if os.path.isdir(value):
        raise click.BadParameter(f"{value} is a directory", ctx=ctx, param=param)
    if not os.path.isdir(folder):
        raise click.BadParameter(f"cannot write {value}: no folder {folder}", ctx=ctx, param=param)
    if not os.access(folder, os.W_OK) or (os.path.exists(value) and not os.access(value, os.W_OK)):
        raise click.BadParameter(f"cannot write {value}: permission denied", ctx=ctx, param=param)
    return value


def output_option(*names: str, help: str):
    return click.option(*names, type=click.Path(dir_okay=False), callback=check_output, help=help)


def _with_detail(exc: UseCaseError) -> str:
    """The message, and the operator's detail (the database's URL, the driver's line) when there is one."""
    return f"{exc} ({exc.detail})" if getattr(exc, "detail", "") else str(exc)


def handles_errors(fn):
    """Every use-case error, bad flag value or failed write as one line and its exit status; a bug
    as one line too (HOPPER_DEBUG=1 shows its traceback)."""
    @wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except UseCaseError as exc:
            fail(_with_detail(exc), exc.exit_code)
        except OSError as exc:  # an output file that cannot be written, ...
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            fail(f"{where}{exc.strerror or exc}", 1)
        except (click.ClickException, click.exceptions.Exit, click.exceptions.Abort, KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:
            known = translate(exc)
            if known is not None:
                fail(_with_detail(known), known.exit_code)
            if os.environ.get("HOPPER_DEBUG"):
                raise
            fail(f"internal error: {exc.__class__.__name__}: {exc} (HOPPER_DEBUG=1 shows the traceback)", 1)

    return wrapper


class HopperGroup(click.Group):
    """A group whose usage errors are one line (`error: ...`, exit status 2), like every other error."""

    def command(self, *args, **kwargs):
        decorator = super().command(*args, **kwargs)
        return lambda f: decorator(handles_errors(f))

    def group(self, *args, **kwargs):
        kwargs.setdefault("cls", HopperGroup)
        return super().group(*args, **kwargs)

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.ClickException as exc:
            where = f" (see {exc.ctx.command_path} --help)" if getattr(exc, "ctx", None) is not None else ""
            fail(f"{exc.format_message()}{where}", exc.exit_code)
        except (click.exceptions.Abort, KeyboardInterrupt):
            click.echo("interrupted", err=True)
            sys.exit(130)
        sys.exit(code if isinstance(code, int) else 0)
