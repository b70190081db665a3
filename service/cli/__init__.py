"""The `hopper` command: parses flags into Settings and request models, calls a use case, renders.

One module per topic (model, db, jobs, policy, plans, serve) plus the rendering; heavy imports
(ray, torch, fastapi) happen inside the commands that need them, so `hopper --help` starts fast.
"""

from __future__ import annotations

import click

from service import __version__
from service.cli import db, jobs, model, plans, policy, robots, serve
from service.cli.common import HopperGroup


@click.group(cls=HopperGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hopper")
def cli() -> None:
    """Feedback motion planning of a spring-mass hopper with composed orbital Lyapunov functions."""


for _topic in (model, db, jobs, policy, plans, robots, serve):
    _topic.register(cli)


def main() -> None:
    cli.main(prog_name="hopper")


__all__ = ["cli", "main"]
