"""How the commands show results: rich tables on a terminal (full width when piped), JSON, CSV."""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, is_dataclass
from datetime import datetime
from enum import Enum

import click
from pydantic import BaseModel

from service.csvio import write_csv


def console(stderr: bool = False):
    from rich.console import Console

    # A fixed width when not on a terminal, so that piped tables are not cut.
    f = sys.stderr if stderr else sys.stdout
    return Console(file=f, width=None if f.isatty() else 140)


def table(title: str, columns, rows, justify: str = "right", wrap: tuple[str, ...] = ()):
    """A rich table. `wrap`: the columns of free text, shown whole (wrapped, left-justified, in the width the
    others leave); the others then keep each cell on one line."""
    from rich.table import Table

    t = Table(title=title)
    for c in columns:
        if c in wrap:
            t.add_column(c, justify="left", overflow="fold")
        else:
            t.add_column(c, justify=justify, no_wrap=bool(wrap))
    for r in rows:
        t.add_row(*[str(c) for c in r])
    console().print(t)


def _plain(obj):
    if isinstance(obj, BaseModel):
        return obj.model_dump(mode="json")
    if isinstance(obj, (list, tuple)):
        return [_plain(o) for o in obj]
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    return obj


def _default(v):
    if isinstance(v, datetime):
        return v.isoformat()
    if isinstance(v, Enum):
        return v.value
    if is_dataclass(v):
        return asdict(v)
    return float(v)  # numpy scalars


def echo_json(obj) -> None:
    click.echo(json.dumps(_plain(obj), indent=2, default=_default))


def emit_csv(output_path: str | None, header, rows, done: str = "") -> None:
    """CSV to the file given, else to standard output (then no note on stderr)."""
    if output_path:
        with open(output_path, "w", newline="") as f:
            write_csv(f, header, rows)
        click.echo(f"wrote {output_path}{done}", err=True)
    else:
        write_csv(sys.stdout, header, rows)


def write_bytes(path: str, data: bytes, what: str = "") -> None:
    with open(path, "wb") as f:
        f.write(data)
    click.echo(f"wrote {path}{what}", err=True)


def when(value) -> str:
    return value.strftime("%Y-%m-%d %H:%M:%S") if value is not None else "-"


def pair(p, fmt: str = "{:g}") -> str:
    return "(" + ", ".join(fmt.format(v) for v in p) + ")"


def timing(p) -> str:
    """A plan's time in its summary line: what it used, and of which planning budget (found or not: the JSON's
    planning_budget_ms, which a trial found missing from the text)."""
    budget = getattr(p, "planning_budget_ms", None)
    return f"{p.elapsed_ms:.1f} ms" + (f" of a {budget:.0f} ms planning budget" if budget is not None else "")


def echo_budget(p) -> None:
    """For a plan whose time ran out: the planning time it had (the rest of its budget went to waiting, loading
    and answering) and the iterations it made in it."""
    if p.status == "time_budget_exceeded" and getattr(p, "planning_budget_ms", None) is not None:
        asked = (p.request or {}).get("time_budget_ms")
        of = f" of the {asked:g} ms budget" if asked else ""
        click.echo(f"planning had {p.planning_budget_ms:.0f} ms{of} and made {p.iterations} iterations in it")
