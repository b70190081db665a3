"""`hopper serve`: the REST API under uvicorn; `hopper runner`: the job runner as a process of its own."""

from __future__ import annotations

import ipaddress
import os
import signal
import subprocess
import threading
import time

import click

from service.cli.common import db_option, open_ctx, settings_from
from service.settings import MAKE_A_TOKEN, weak_token_reason
from service.usecases.errors import InvalidRequest


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a name: whatever it resolves to, it is not known to be this host only


def check_exposure(settings, host: str) -> None:
    """A server others can reach must ask for the token before it changes anything, unless told not to."""
    if settings.api_token is None and not settings.allow_anonymous and not is_loopback(host):
        raise InvalidRequest(f"refusing to serve on {host} without HOPPER_API_TOKEN: anyone who reaches it could "
                             "submit, cancel and delete jobs. Set HOPPER_API_TOKEN (`python -c 'import secrets; "
                             "print(secrets.token_urlsafe(32))'` makes one), or HOPPER_ALLOW_ANONYMOUS=true to "
                             "serve without one")


def check_token(settings) -> None:
    """A token a guesser tries first, or one too short to be a secret, is refused: the session cookie and
    the CSRF value are functions of it, so whoever guesses it holds every write."""
    if settings.api_token is None:
        return
    reason = weak_token_reason(settings.api_token.get_secret_value())
    if reason is not None:
        raise InvalidRequest(f"refusing HOPPER_API_TOKEN: {reason}; {MAKE_A_TOKEN}")


def proxy_options(settings) -> dict:
    """uvicorn's handling of X-Forwarded-For: believed only from HOPPER_TRUSTED_PROXIES (uvicorn's own
    default trusts 127.0.0.1, so any local client could name the address it is rate-limited as)."""
    if not settings.trusted_proxies:
        return {"proxy_headers": False}
    return {"proxy_headers": True, "forwarded_allow_ips": ",".join(settings.trusted_proxies)}


def _serve_one(settings, host: str, port: int) -> None:
    import uvicorn

    from service.api.app import create_app

    uvicorn.run(create_app(settings), host=host, port=port, log_level="info", timeout_graceful_shutdown=10,
                **proxy_options(settings))


#: How long uvicorn's supervisor waits for a worker process to answer its ping before it kills and replaces
#: it. Its default, 5 s, is shorter than a worker's start on a busy machine (importing torch, loading the
#: model's kernels hold the interpreter): on 2 cores at a load of 8, 4 starting workers were killed in
#: turn ("Child process ... died") and the service took minutes to answer.
WORKER_PING_SECONDS = 60


def _serve_many(settings, host: str, port: int, workers: int) -> None:
    """N uvicorn worker processes, each an app without a job runner, and exactly one runner here, in
    the supervising process. The schema is migrated once, here, before any worker starts."""
    import uvicorn

    from service.usecases.context import open_context
    from service.runner.jobrunner import JobRunner

    ctx = open_context(settings, migrate=True)
    runner = JobRunner(ctx.store, settings) if settings.run_jobs else None
    os.environ["HOPPER_DATABASE_URL"] = settings.database_url  # the workers read their settings from here
    os.environ["HOPPER_RUN_JOBS"] = "false"
    if runner is not None:
        runner.start()
    try:
        uvicorn.run("service.api.app:app_from_environment", factory=True, workers=workers, host=host, port=port,
                    log_level="info", timeout_graceful_shutdown=10, timeout_worker_healthcheck=WORKER_PING_SECONDS,
                    **proxy_options(settings))
    finally:
        if runner is not None:
            runner.shutdown()  # its running jobs go back to the queue
        ctx.close()


def compile_kernels_aside() -> subprocess.Popen:
    """The model's numba kernels compiled in a process of their own while the server starts (workers/kernels.py):
    on a fresh checkout the first online execution compiled them inside its request (67 s at a 3 s limit, found
    by a new user's trial), and the API's own process never loads the solver. Loaded from the cache: 2-3 s."""
    import sys

    return subprocess.Popen([sys.executable, "-m", "workers.kernels"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _join_cluster(address: str | None) -> None:
    """`ray start --address ... --num-cpus=0` here: Ray 2.61 connects a driver only from a node of the
    cluster ("No node info found matching attributes", seen in the compose stack's runner container)."""
    if not address:
        raise InvalidRequest("--join-cluster needs the cluster's address (--ray-address or RAY_ADDRESS)")
    deadline = time.monotonic() + 120  # the head may still be starting
    while True:
        r = subprocess.run(["ray", "start", f"--address={address}", "--num-cpus=0", "--disable-usage-stats"],
                           capture_output=True, text=True)
        if r.returncode == 0:
            click.echo(f"joined the Ray cluster at {address} as a node without CPUs", err=True)
            return
        if time.monotonic() > deadline:
            raise InvalidRequest(f"cannot join the Ray cluster at {address}: {(r.stderr or r.stdout).strip()[-500:]}")
        time.sleep(2)


def register(cli: click.Group) -> None:
    @cli.command(short_help='Start the REST API under uvicorn.')
    @click.option("--host", default="127.0.0.1", show_default=True)
    @click.option("--port", type=click.IntRange(0, 65535), default=8000, show_default=True)
    @click.option("--workers", type=click.IntRange(1, 64), default=None,
                  help="uvicorn worker processes (default: the number of cores); one job runner in all")
    @db_option
    def serve(host, port, workers, db_url) -> None:
        """Start the REST API (FastAPI under uvicorn); OpenAPI docs at /docs. With several worker
        processes the job runner runs once, in the supervising process."""
        settings = settings_from(database_url=db_url)
        check_token(settings)
        check_exposure(settings, host)
        n = workers or os.cpu_count() or 1
        compile_kernels_aside()
        if n == 1:
            _serve_one(settings, host, port)
        else:
            _serve_many(settings, host, port, n)

    @cli.command(short_help="Run queued jobs on Ray: claim, drive, hand back on SIGTERM.")
    @db_option
    @click.option("--ray-address", default=None, help="the Ray cluster to drive jobs on (default: $RAY_ADDRESS, "
                  "else a private local one)")
    @click.option("--join-cluster", is_flag=True, help="first join the cluster as a Ray node without CPUs, and stop "
                  "this machine's Ray processes at exit (for a container that is not a node: Ray refuses a driver "
                  "elsewhere)")
    def runner(db_url, ray_address, join_cluster) -> None:
        """Claim queued jobs from the store (an atomic claim: several runners against one database each
        run a job once), drive them on Ray, and take over a running job whose driver's heartbeat stopped.
        SIGTERM or Ctrl-C hands its running jobs back to the queue."""
        import logging

        from service.runner.jobrunner import JobRunner

        logging.basicConfig(level=logging.WARNING, format="%(message)s")
        logging.getLogger("hopper.jobs").setLevel(logging.INFO)  # a line per job it takes
        ctx = open_ctx(db_url, ray_address=ray_address)
        if join_cluster:
            _join_cluster(ctx.settings.ray_address)
        stop = threading.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: stop.set())
        job_runner = JobRunner(ctx.store, ctx.settings)
        job_runner.start(warm=True)  # its Ray cluster up and kept between jobs: a job handed over starts at once
        click.echo(f"{job_runner.name}: taking jobs from {ctx.store.safe_url}", err=True)
        try:
            while not stop.wait(0.5):
                pass
        finally:
            job_runner.shutdown()
            ctx.close()
            if join_cluster:
                subprocess.run(["ray", "stop", "--force"], capture_output=True)
            click.echo(f"{job_runner.name}: stopped; its running jobs are queued again", err=True)
