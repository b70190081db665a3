"""The import rules of the README's architecture, checked on the source (an AST walk) and at run time.

db <- workers <- service; inside service: adapters (api, cli) <- usecases <- figures, planning.
"""

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

#: What the front doors must reach only through a use case.
ADAPTER_FORBIDDEN = ("workers.fanout", "workers.train", "workers.trajopt", "workers.jobs", "workers.raycluster",
                     "db.store", "db.session", "db.models", "service.planning")
RULES = {
    "db": ("workers", "service"),
    "workers": ("service",),
    "service.planning": ("service.usecases", "service.api", "service.cli", "service.figures"),
    "service.figures": ("service.usecases", "service.api", "service.cli"),
    "service.usecases": ("service.api", "service.cli"),
    "service.api": ADAPTER_FORBIDDEN + ("service.cli",),
    "service.cli": ADAPTER_FORBIDDEN + ("service.api.routes",),
}


def _module(path: Path, root: Path) -> str:
    return ".".join(path.relative_to(root).with_suffix("").parts).removesuffix(".__init__")


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
    return out


def _violations(root: Path = REPO) -> list[str]:
    bad = []
    for package in ("db", "workers", "service"):
        for path in sorted((root / package).rglob("*.py")):
            mod = _module(path, root)
            rule = max((p for p in RULES if mod == p or mod.startswith(p + ".")), key=len, default=None)
            for line, imported in _imports(path):
                for forbidden in RULES.get(rule, ()):
                    if imported == forbidden or imported.startswith(forbidden + "."):
                        bad.append(f"{path.relative_to(root)}:{line}: {mod} imports {imported} ({rule} must not "
                                   f"import {forbidden})")
    return bad


def test_imports_run_one_way():
    assert _violations() == []


@pytest.mark.parametrize("where, line", [("db/_planted.py", "from service.settings import Settings"),
                                         ("service/planning/_planted.py", "from service.figures import plan_figure")])
def test_the_check_can_fail(tmp_path, where, line):
    # a violation planted in a copy of the tree is found: the walk really reads the files (and the
    # checkout is never written to)
    for package in ("db", "workers", "service"):
        shutil.copytree(REPO / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    assert _violations(tmp_path) == []
    (tmp_path / where).write_text(line + "\n")
    assert any("_planted" in v for v in _violations(tmp_path))


RUNTIME = r"""
import sys
from fastapi.testclient import TestClient
from service.api.app import create_app
from service.settings import Settings

app = create_app(Settings(database_url="sqlite:///" + sys.argv[1], run_jobs=False))
with TestClient(app) as c:
    assert c.post("/jobs/optimise", json={"fixed_points": [[3, 1.5]], "grid": [2, 3]}).status_code == 202
    assert c.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3]}).status_code == 503  # no policy yet
    assert c.get("/samples").status_code == 200
loaded = [m for m in ("workers.trajopt.solver", "workers.fanout", "workers.train", "torch") if m in sys.modules]
print(",".join(loaded))
"""


def test_the_api_never_loads_the_solver_fanout_training_or_torch(tmp_path):
    out = subprocess.run([sys.executable, "-c", RUNTIME, str(tmp_path / "h.db")], capture_output=True, text=True,
                         cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""


@pytest.mark.parametrize("name", ["workers.trajopt.solver", "workers.fanout"])
def test_the_runtime_check_can_fail(tmp_path, name):
    code = RUNTIME.replace("loaded = ", f"import {name}\nloaded = ")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "h.db")], capture_output=True, text=True,
                         cwd=REPO, timeout=120)
    assert name in out.stdout
