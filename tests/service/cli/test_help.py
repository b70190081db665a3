"""`hopper --help` lists every command with a summary that reads as a whole sentence."""

import click
import pytest
from click.testing import CliRunner

from service import __version__
from service.cli import COMMANDS, cli

cli.load_all()  # (a command's topic is imported when it is asked for: here every one, to read them all)


def test_every_command_is_where_the_table_says():
    # the lazy group finds a command through COMMANDS: a command its module adds but the table lacks would be missing
    assert sorted(cli.commands) == sorted(COMMANDS)
    for name, topic in COMMANDS.items():
        assert cli.commands[name].callback.__module__ == f"service.cli.{topic}", name


def _commands(group: click.Group, path=("hopper",)):
    for name, cmd in group.commands.items():
        yield (*path, name), cmd
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, (*path, name))


@pytest.mark.parametrize("path, cmd", list(_commands(cli)), ids=lambda v: " ".join(v) if isinstance(v, tuple) else "")
def test_every_summary_is_a_sentence(path, cmd):
    # the width a group listing gives a summary at 80 columns, less the longest command name
    shown = cmd.get_short_help_str(limit=80 - 6 - max(len(n) for n in cli.commands))
    assert shown.endswith(".") and not shown.endswith("..."), (path, shown)
    assert shown.count("(") == shown.count(")"), (path, shown)
    assert not shown.endswith(("Eqs.", "Fig.", "e.g.", "i.e.")), (path, shown)


def test_the_listing_shows_them_uncut():
    out = CliRunner().invoke(cli, ["--help"], terminal_width=80).output
    listed = out.split("Commands:")[1]
    assert "..." not in listed and "Solve Eqs." not in listed and "(Fig." not in listed


def test_one_version_string():
    from service.api.app import create_app
    from service.settings import Settings

    out = CliRunner().invoke(cli, ["--version"]).output
    assert out.strip() == f"hopper, version {__version__}"
    assert create_app(Settings(database_url="sqlite://")).version == __version__
    import tomllib
    from tests.conftest import REPO

    assert tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"] == __version__
