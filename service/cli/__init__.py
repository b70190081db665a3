"""The `hopper` command: parses flags into Settings and request models, calls a use case, renders.

One module per topic (model, db, jobs, policy, plans, logged_plans, robots, serve, terrains) plus the rendering. A
command imports its own topic's module only (COMMANDS): `hopper optimise`, which hands its job to a runner, loads
neither the planning layer nor the policy's code; heavy imports (ray, torch, fastapi) happen inside the commands that
need them. `hopper --help` lists every command, and so imports every topic.
"""

from __future__ import annotations

import gc
import importlib

import click

from service import __version__
from service.cli.common import HopperGroup

#: The topic module (service/cli/NAME.py, its register()) of each top-level command.
COMMANDS = {
    "limit-cycle": "model", "simulate": "model", "db": "db", "jobs": "jobs", "optimise": "jobs",
    "policies": "policy", "predict": "policy", "train": "policy", "validate": "policy",
    "benchmark": "plans", "execute": "plans", "plan": "plans", "plans": "logged_plans", "scenarios": "plans",
    "robots": "robots",
    "runner": "serve", "serve": "serve", "terrains": "terrains",
}


class TopicGroup(HopperGroup):
    """The top-level group: a command's topic module is imported (and registers its commands) when it is asked for."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.topics_loaded: set[str] = set()

    def load(self, topic: str) -> None:
        if topic not in self.topics_loaded:
            self.topics_loaded.add(topic)
            importlib.import_module(f"service.cli.{topic}").register(self)

    def load_all(self) -> "TopicGroup":
        for topic in dict.fromkeys(COMMANDS.values()):
            self.load(topic)
        return self

    def list_commands(self, ctx) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx, name: str):
        if name in COMMANDS:
            self.load(COMMANDS[name])
        return super().get_command(ctx, name)


@click.group(cls=TopicGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hopper")
def cli() -> None:
    """Feedback motion planning of a spring-mass hopper with composed orbital Lyapunov functions."""


def main() -> None:
    try:
        cli.main(prog_name="hopper")
    finally:
        # The interpreter's teardown collects every object the imports made (SQLAlchemy's, pydantic's, numpy's):
        # 0.5-0.6 s of CPU after a handed job's last line was printed. Frozen objects are left to the exit
        # instead; atexit handlers (Ray's shutdown, logging's flush) still run.
        gc.freeze()


__all__ = ["COMMANDS", "cli", "main"]
