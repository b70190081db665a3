"""Every command, given bad input, answers with one line on standard error and exit status 2 (bad
input) or 1 (the work failed), never a traceback. The cases are tools/cli_errors.py's; docs/usage/errors.md lists
them with their answers (`make docs` writes it), and each case here checks its row there."""

import pytest
from click.testing import CliRunner

from service.cli import cli
from tools.cli_errors import CASES, run, write_files
from tools.gendocs import ERRORS_PAGE, error_row


@pytest.fixture
def files(tmp_path):
    return write_files(tmp_path)


@pytest.mark.parametrize("args,status,phrase", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_bad_input_gets_one_line_and_its_status(files, args, status, phrase):
    res = run(args, files)
    lines = res.stderr.strip().splitlines()
    assert res.exit_code == status, res.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in res.output, res.stderr
    assert phrase in lines[0]
    if any(":pw@" in a for a in args):  # a URL's password is never printed, beside its mask or anywhere
        assert "pw" not in res.stdout + res.stderr, res.stderr
    row = error_row(args, res.exit_code, lines[0], files)
    assert row in ERRORS_PAGE.read_text().splitlines(), f"docs/usage/errors.md lacks {row!r}: run `make docs`"


def test_a_bad_setting_in_the_environment_is_named(files, monkeypatch):
    monkeypatch.setenv("HOPPER_MAX_JOB_SOLVES", "lots")
    res = CliRunner().invoke(cli, ["jobs", "list", "--db", f"sqlite:///{files / 'h.db'}"], catch_exceptions=False)
    assert res.exit_code == 2 and res.stderr.startswith("error: HOPPER_MAX_JOB_SOLVES: Input should be a valid integer")


def test_help_is_not_an_error():
    res = CliRunner().invoke(cli, ["plan", "--help"], catch_exceptions=False)
    assert res.exit_code == 0 and "--from" in res.stdout
