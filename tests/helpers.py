"""Test helpers: the paper authors' table loaded into a store as an optimisation job."""

from __future__ import annotations

import subprocess
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from db.records import JobKind, JobStatus
from workers.jobspec import OptimiseJobSpec
from workers.reference_data import PAPER_FIXED_POINTS, paper_theta_star, load_table


#: The job the interruption tests stop mid-job (a kill, Ctrl-C, a cancel, a restart, a node lost). Its
#: length does not decide whether the stop lands mid-job: the tests hold its last fixed point's chunks
#: (ChunkHold below) until they have stopped it; 180 rows of the other three can be stored before that.
LONG_JOB_FIXED_POINTS = [(2.0, 1.3), (3.0, 1.5), (4.0, 1.4), (5.0, 1.6)]
LONG_JOB_GRID = (4, 15)
LONG_JOB = dict(fixed_points=LONG_JOB_FIXED_POINTS,
                sampler={"kind": "grid", "levels": LONG_JOB_GRID[0], "angles": LONG_JOB_GRID[1]}, chunk_size=5)
LONG_JOB_N = len(LONG_JOB_FIXED_POINTS) * LONG_JOB_GRID[0] * LONG_JOB_GRID[1]


def store_paper_table(store, fixed_points=PAPER_FIXED_POINTS) -> int:
    """Insert the paper's 735 rows (their controls and next states) as a completed optimisation job."""
    t = load_table("paper_table.csv")
    lc = paper_theta_star()
    spec = OptimiseJobSpec(fixed_points=list(fixed_points))  # the paper's controls: theta in [0, 1]
    spec.settings["bounds"]["theta"] = (0.0, 1.0)
    job_id = store.jobs.create(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=spec.n_total,
                              status=JobStatus.COMPLETED).id
    for fp in fixed_points:
        sel = np.where((t["fixed_xdot"] == fp[0]) & (t["fixed_y"] == fp[1]))[0]
        fid = store.fixed_points.upsert(xdot=fp[0], y=fp[1], theta_star=lc[fp], cycle_mcot=float(t["mcot"][sel[0]]),
                                       params=spec.optimise_settings.params.as_dict())
        rows = []
        for n, i in enumerate(sel):
            lv = float(t["level"][i])
            dv = ((t["next_xdot"][i] - fp[0]) / 1.0) ** 2 + ((t["next_y"][i] - fp[1]) / 0.3) ** 2
            rows.append(dict(ic_index=n, level=lv, angle_index=int(t["angle_index"][i]), xdot=float(t["xdot"][i]),
                             y=float(t["y"][i]), theta=float(t["theta"][i]), p_c=float(t["p_c"][i]),
                             p_r=float(t["p_r"][i]), next_xdot=float(t["next_xdot"][i]), next_y=float(t["next_y"][i]),
                             v_k=lv, v_next=float(dv), step_mcot=float(t["mcot"][i]),
                             feasible=bool(t["snopt_exitflag"][i] == 1),
                             status="fixed_point" if lv == 0 else "solved", message="paper", nit=0, nfev=0,
                             solve_time=0.0, worker="paper"))
        store.samples.upsert(job_id=job_id, fixed_point_id=fid, rows=rows)
    store.jobs.refresh_counts(job_id)
    return job_id


def assert_store_checks(store) -> None:
    """`hopper db check` on this store passes: counters, orphans, cycles, decay bounds, checksums."""
    from service.settings import Settings
    from service.usecases.context import Context
    from service.usecases.database import check_store

    report = check_store(Context(Settings(database_url=store.url.render_as_string(hide_password=False)), store))
    assert report.ok, [i for i in report.items if not i.ok]


def quick_policy(folder):
    """A policy fitted in seconds to the paper's table (good enough to plan the paper's scenarios)."""
    from db.store import Store
    from workers.policy import load_policy
    from workers.train import TrainConfig, train_policy

    store = Store(f"sqlite:///{folder / 'h.db'}")
    store.migrate()
    store_paper_table(store)
    train_policy(store, config=TrainConfig(epochs=400, lbfgs_iterations=300, ensemble=1, validation_points=()),
                 checkpoint_dir=folder / "ck")
    return load_policy(store)


def physics(trials) -> list[list[dict]]:
    """Every step of every trial without the controller's own timing (solve_ms): what the same seed
    must reproduce."""
    return [[r.model_dump(exclude={"solve_ms"}) for r in t.records] for t in trials]


def store_other_policy(store, policy_id: int) -> int:
    """A second policy in the store, newer than `policy_id` and answering differently: its weights,
    with the output layer's bias of every member moved by 0.5 (so "the named policy" is not the
    latest, and a use case that read the latest would give other controls)."""
    from safetensors.numpy import load

    from workers.policy import sha256_hex, to_checkpoint

    row = store.policies.get(policy_id)
    tensors = dict(load(row.checkpoint))
    n_layers = row.meta["architecture"]["n_layers"]
    for k in [k for k in tensors if k.endswith(f"layers.{n_layers - 1}.bias")]:
        tensors[k] = tensors[k] + 0.5
    blob = to_checkpoint(tensors, row.meta)
    return store.policies.add(checkpoint=blob, sha256=sha256_hex(blob), meta=row.meta, n_rows=row.n_rows,
                              trained_on=row.trained_on)


def wait_until(condition, what: str, timeout: float = 120.0, every: float = 0.05):
    """condition()'s first true value, polled until `timeout` s; past it an AssertionError naming `what`
    (a wait in a test stands for a condition, and never hangs the suite)."""
    import time

    deadline = time.monotonic() + timeout
    while True:
        out = condition()
        if out:
            return out
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout} s")
        time.sleep(every)


class Threads:
    """Threads whose exceptions reach the test: join() re-raises the first one in the main thread."""

    def __init__(self, target, n: int):
        import threading

        self.errors: list[BaseException] = []

        def run():
            try:
                target()
            except BaseException as exc:  # noqa: BLE001 - handed to the main thread
                self.errors.append(exc)

        self.threads = [threading.Thread(target=run, daemon=True) for _ in range(n)]
        for t in self.threads:
            t.start()

    def join(self, timeout: float = 120.0) -> None:
        import time

        deadline = time.monotonic() + timeout
        for t in self.threads:
            t.join(max(0.0, deadline - time.monotonic()))
        assert not any(t.is_alive() for t in self.threads), f"threads still running after {timeout} s"
        if self.errors:
            raise self.errors[0]


class ChunkHold:
    """workers.testhold's hook: while held, the Ray tasks of `fixed_point` (an optimisation job's chunks
    of it, a funnels job's task of it), or the chunk of an execution's trials holding trial index
    `trial`, wait before they work, so a job with them cannot complete: an interruption (a kill, a
    Ctrl-C, `hopper jobs cancel`, a node lost) always lands mid-job. Release it in a `finally`."""

    def __init__(self, fixed_point=None, *, trial: int | None = None):
        import os

        from workers.testhold import TEST_HOLD_ENV, fixed_point_key, trial_key

        assert (fixed_point is None) != (trial is None), "hold a fixed point or a trial, one of them"
        self.path = Path(os.environ[TEST_HOLD_ENV])  # set by tests/conftest.py for every Ray process
        self.key = fixed_point_key(fixed_point) if trial is None else trial_key(trial)

    def __enter__(self):
        import os

        from workers.testhold import entered_path

        Path(entered_path(str(self.path))).unlink(missing_ok=True)  # (one of an earlier hold's tasks)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(self.key)
        os.replace(tmp, self.path)  # whole at once: a task never reads half of it
        return self

    def wait_entered(self, timeout: float = 120.0) -> None:
        """Until a task of the held key has started waiting (so its job got that far)."""
        from workers.testhold import entered_path

        wait_until(lambda: Path(entered_path(str(self.path))).exists(), f"a task held on {self.key}", timeout=timeout)

    def release(self) -> None:
        from workers.testhold import entered_path

        self.path.unlink(missing_ok=True)
        Path(entered_path(str(self.path))).unlink(missing_ok=True)

    def __exit__(self, *exc) -> None:
        self.release()


def wait_served(base: str, server, timeout: float = 90.0) -> None:
    """Until `hopper serve` (the Popen `server`) answers GET /health at base with 200; fails, with its
    last stderr, when it exits or the deadline passes (so a test never hangs on a server that died)."""
    import time

    import httpx

    deadline = time.time() + timeout
    while True:
        try:
            if httpx.get(f"{base}/health").status_code == 200:
                return
        except httpx.TransportError:
            pass
        if time.time() > deadline or server.poll() is not None:
            if server.poll() is None:
                server.kill()  # first: reading the stderr of a server still running would wait for ever
                server.wait(timeout=30)
            raise AssertionError(f"hopper serve did not answer /health within {timeout} s (exit code "
                                 f"{server.returncode}): {server.stderr.read()[-2000:] if server.stderr else ''}")
        time.sleep(0.2)


@contextmanager
def served(argv: list[str], port: int, *, timeout: float = 90.0, **popen):
    """The server `argv` (subprocess.Popen with the keywords `popen`) answering on the loopback port, until the
    block ends (terminated, killed if it will not stop); yields its base URL. wait_served's deadline."""
    server = subprocess.Popen(argv, **popen)
    base = f"http://127.0.0.1:{port}"
    try:
        wait_served(base, server, timeout=timeout)
        yield base
    finally:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
