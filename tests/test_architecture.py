"""The import rules of the README's architecture, checked on the source (an AST walk) and at run time.

db <- workers <- service; inside service: adapters (api, cli) and the runner <- usecases <- figures, planning;
the use cases record jobs but never run them (no fan-out, driver or runner module); no import circle
inside the packages; and no module over 300 lines.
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
#: What runs jobs: the fan-outs, the drivers (their skeleton, workers.jobs), training, the runner package.
JOB_RUNNING = ("workers.fanout", "workers.funnels_job", "workers.train", "workers.jobs", "service.runner")
RULES = {
    "db": ("workers", "service"),
    "workers": ("service",),
    "service.planning": ("service.usecases", "service.api", "service.cli", "service.figures", "service.runner"),
    "service.figures": ("service.usecases", "service.api", "service.cli", "service.runner"),
    "service.usecases": ("service.api", "service.cli") + JOB_RUNNING,
    "service.runner": ("service.api", "service.cli"),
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
                                         ("service/planning/_planted.py", "from service.figures import plan_figure"),
                                         ("service/usecases/_planted.py", "from workers.fanout import OptimiseDriver"),
                                         ("service/usecases/_planted.py", "import service.runner.jobrunner"),
                                         ("service/runner/_planted.py", "from service.api.app import create_app")])
def test_the_check_can_fail(tmp_path, where, line):
    # a violation planted in a copy of the tree is found: the walk really reads the files (and the
    # checkout is never written to)
    for package in ("db", "workers", "service"):
        shutil.copytree(REPO / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    assert _violations(tmp_path) == []
    (tmp_path / where).write_text(line + "\n")
    assert any("_planted" in v for v in _violations(tmp_path))


def _modules(root: Path) -> dict[str, Path]:
    return {_module(path, root): path for package in ("db", "workers", "service")
            for path in sorted((root / package).rglob("*.py"))}


def _imported_modules(path: Path, mod: str, modules: dict[str, Path]) -> set[str]:
    """The modules of the packages `mod` imports, at module level or inside a function alike (both run, and a
    function's import is a circle waiting for its first call), guarded by TYPE_CHECKING or not (the reader of
    the code sees the circle either way). `from pkg import sub` imports the module pkg.sub when there is one
    (as import tools count it: pkg's own __init__ runs first for any of its modules, which is no circle)."""
    def owner(name: str) -> str | None:  # the longest module prefix of a dotted name
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package of this module, up level - 1 packages
                up = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        out.update(m for m in map(owner, names) if m is not None and m != mod)
    return out


def _circles(root: Path = REPO) -> list[list[str]]:
    """Every import circle among the packages' modules: the strongly connected components of more than one
    module of the import graph (Tarjan's algorithm, iterative), each sorted, in sorted order."""
    modules = _modules(root)
    graph = {m: sorted(_imported_modules(p, m, modules)) for m, p in modules.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for top in graph:
        if top in index:
            continue
        work = [(top, iter(graph[top]))]
        index[top] = low[top] = len(index)
        stack.append(top)
        on_stack.add(top)
        while work:
            v, edges = work[-1]
            w = next(edges, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(graph[w])))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return sorted(found)


def test_no_import_circle_inside_the_packages():
    assert _circles() == []


PLANTED_CIRCLES = {
    # a module-level import one way, a function-level one back (the shape rrt.py <-> sst.py had)
    "function-level": {"service/planning/_planted_a.py": "from service.planning._planted_b import B\nA = 1\n",
                       "service/planning/_planted_b.py": "B = 2\n\n\ndef late():\n"
                                                         "    from service.planning._planted_a import A\n    return A\n"},
    # three modules, `from package import module` and a relative import on the way
    "three, relative": {"workers/_planted_p.py": "from workers import _planted_q\n",
                        "workers/_planted_q.py": "from . import _planted_r\n",
                        "workers/_planted_r.py": "import workers._planted_p\n"},
}


@pytest.mark.parametrize("planted", PLANTED_CIRCLES.values(), ids=PLANTED_CIRCLES)
def test_the_circle_check_can_fail(tmp_path, planted):
    # a circle planted in a copy of the tree is found, and only its modules are named
    for package in ("db", "workers", "service"):
        shutil.copytree(REPO / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    before = _circles(tmp_path)
    for where, text in planted.items():
        (tmp_path / where).write_text(text)
    new = [c for c in _circles(tmp_path) if c not in before]
    assert new == [sorted(_module(tmp_path / where, tmp_path) for where in planted)]


#: A module holds one part: at most this many lines (issue 30), outside the migrations and the numba kernel (the
#: model's equations compiled into one unit, split only at numba's cost).
MAX_MODULE_LINES = 300
LONG_ALLOWED = ("workers/model/fast.py",)


def _long_modules(root: Path = REPO) -> list[str]:
    found = []
    for package in ("db", "workers", "service"):
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            if "/migrations/" in rel or rel in LONG_ALLOWED:
                continue
            n = len(path.read_text().splitlines())
            if n > MAX_MODULE_LINES:
                found.append(f"{rel}: {n} lines")
    return found


def test_no_module_over_300_lines():
    assert _long_modules() == []


def test_the_length_check_can_fail(tmp_path):
    for package in ("db", "workers", "service"):
        shutil.copytree(REPO / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "service" / "planning" / "_planted_long.py").write_text("x = 1\n" * 301)
    (tmp_path / "db" / "migrations" / "_planted_long.py").write_text("x = 1\n" * 301)  # migrations are spared
    assert _long_modules(tmp_path) == ["service/planning/_planted_long.py: 301 lines"]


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


HANDED = r"""
import sys
from dataclasses import asdict
from db.store import Store
from workers.model.cycle_version import LIMIT_CYCLE_VERSION
from workers.model.robot import PAPER

url = "sqlite:///" + sys.argv[1]
if sys.argv[2] == "prepare":  # a migrated store that holds the cycle the job names (as a runner leaves it)
    s = Store(url)
    s.migrate()
    s.fixed_points.upsert(xdot=3.0, y=1.5, theta_star=0.2, cycle_mcot=0.7, params=asdict(PAPER.params),
                          cycle_version=LIMIT_CYCLE_VERSION)
    raise SystemExit
from service.cli import cli
from service.cli.common import build, open_ctx

cli.get_command(None, "optimise")
from service.usecases import jobs

ctx = open_ctx(url)
job = jobs.submit_optimise(ctx, build(jobs.OptimiseJobRequest, fixed_points=[(3.0, 1.5)], grid=(2, 3)))
assert job.status == jobs.JobStatus.QUEUED and job.n_total == 6, job
print(",".join(m for m in ("numba", "scipy", "alembic", "ray", "torch", "fastapi", "workers.trajopt.problem")
               if m in sys.modules))
"""


def test_a_job_handed_to_a_runner_loads_neither_numba_nor_alembic(tmp_path):
    """`hopper optimise` with a runner up validates and stores its job without the model's kernels (numba,
    scipy: the cycle is read from the store) or Alembic (the schema's revision read plainly): issue 33."""
    db = str(tmp_path / "h.db")
    for step in ("prepare", "submit"):
        out = subprocess.run([sys.executable, "-c", HANDED, db, step], capture_output=True, text=True, cwd=REPO,
                             timeout=120)
        assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
