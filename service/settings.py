"""Every setting of every entry point, in one class read from the environment (HOPPER_*; Ray's
own RAY_ADDRESS too). The CLI turns its flags into the same class, so a default or a limit is
decided here once."""

from __future__ import annotations

from typing import Annotated

from pydantic import AliasChoices, Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from db.url import DEFAULT_URL

#: anyio's default worker threads: the API's sync routes run there, so no more may be in flight at once
#: (else the extra ones would hold a slot while waiting for a thread, and /health behind them).
MAX_IN_FLIGHT_LIMIT = 40


#: How to make a token worth the name (the weak-token refusals quote it).
MAKE_A_TOKEN = """make one with `python -c "import secrets; print(secrets.token_urlsafe(32))"`"""
#: The shortest token `hopper serve` accepts: token_urlsafe(16) is 22 characters (128 bits).
MIN_TOKEN_CHARS = 22
#: Tokens an example or a tutorial writes: a guesser tries them first.
PLACEHOLDER_TOKENS = frozenset({"change-me", "changeme", "change_me", "secret", "password", "token", "hopper",
                                "test", "example", "xxx", "none", "null", "admin"})


def weak_token_reason(token: str) -> str | None:
    """Why `token` is not a secret (empty, short, a placeholder or one character repeated), or None."""
    t = token.strip()
    if not t:
        return "it is empty"
    if t.lower() in PLACEHOLDER_TOKENS or "change" in t.lower() and "me" in t.lower():
        return f"{t!r} is a placeholder"
    if len(set(t)) < 4:
        return "it repeats a few characters"
    if len(t) < MIN_TOKEN_CHARS:
        return f"it has {len(t)} characters, fewer than {MIN_TOKEN_CHARS}"
    return None


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="HOPPER_", extra="ignore")

    # the store
    database_url: str = Field(DEFAULT_URL, description="sqlite:///FILE or postgresql://USER@HOST:PORT/DB")
    db_retry_seconds: float = Field(30.0, ge=0, description="how long a lost database connection is retried")
    # Ray
    ray_address: str | None = Field(default=None, validation_alias=AliasChoices("RAY_ADDRESS", "HOPPER_RAY_ADDRESS"),
                                    description="the Ray cluster to join (default: a private local one)")
    ray_num_cpus: int | None = Field(None, ge=1, description="CPUs of a private local Ray cluster (default: all)")
    # training
    checkpoint_dir: str = Field("checkpoints", description="where policy files are written (their bytes go into the "
                                "store too)")
    # jobs
    max_job_solves: int = Field(1_000_000, ge=1, description="the most optimisations one job may ask for")
    run_jobs: bool = Field(True, description="the API runs a job runner of its own (false: `hopper runner` "
                           "processes run the jobs)")
    job_poll_seconds: float = Field(0.25, gt=0, description="how often a runner looks for queued jobs")
    listen_for_jobs: bool = Field(True, description="on Postgres, a runner is woken by a queued job and `hopper "
                                  "optimise` by its handed job's changes (LISTEN/NOTIFY) instead of waiting for the "
                                  "next poll (false: poll only, e.g. behind a pooler that does not pass LISTEN on)")
    stale_job_seconds: float = Field(30.0, gt=0, description="a running job whose driver sent no heartbeat for this "
                                     "long is taken over by a runner (drivers beat every 2 s)")
    # planning
    plan_time_budget_ms: float = Field(2000.0, gt=0, le=10_000, description="a plan request's time budget unless it asks")
    max_execution_trials: int = Field(1000, ge=1, le=1000, description="the most trials one execution may ask for")
    sync_execution_steps: int = Field(2000, ge=0, description="executions of at most this many simulated steps "
                                      "(trials x (the plan's steps + hold)) are answered in the request; longer ones "
                                      "run as a job (202)")
    sync_execution_seconds: float = Field(30.0, gt=0, description="an execution answered in its request that is "
                                          "still running after this long is stopped after the trial under way and "
                                          "run as a job instead (202; the same seed, the same trials): steps are not "
                                          "time (2,000 steps of online-replan took 92 s)")
    max_benchmark_runs: int = Field(200, ge=1, le=200, description="the most runs (planners x scenarios x seeds) "
                                    "one benchmark may ask for; it is answered in its request")
    max_benchmark_seconds: float = Field(120.0, gt=0, description="the most planning time one benchmark may ask for "
                                         "(runs x time_budget_ms): it holds a computing slot for as long")
    plan_concurrency: int = Field(2, ge=1, description="plans computed at once; more wait their turn (within their "
                                  "budget). Anonymous requests (no token) may hold all but one of them (at least one): "
                                  "a token holder's request and POST /control find one free")
    anonymous_time_budget_ms: float = Field(2000.0, gt=0, le=10_000, description="the largest time budget an "
                                            "anonymous plan gets (a larger one asked for is cut to this)")
    anonymous_max_nodes: int = Field(2000, ge=1, le=10_000, description="the most tree nodes an anonymous plan may "
                                     "grow (a larger max_nodes asked for is cut to this)")
    # the REST API
    api_token: SecretStr | None = Field(None, description="bearer token for every route that changes state")
    session_max_age_seconds: int = Field(12 * 3600, ge=60, le=30 * 86400,
                                         description="how long a dashboard session (the cookie /ui/login "
                                                     "gives) is valid after its log-in; it is signed with its "
                                                     "issue time, so an older cookie is refused whatever the "
                                                     "browser kept")
    api_token_reads: bool = Field(False, description="require the token for reads and plans too")
    allow_anonymous: bool = Field(False, description="let `hopper serve` bind a non-loopback address without "
                                  "HOPPER_API_TOKEN (anyone who reaches it may then submit and delete jobs)")
    max_body_bytes: int = Field(1 << 20, ge=1024, description="larger request bodies get 413")
    max_in_flight: int = Field(32, ge=1, le=MAX_IN_FLIGHT_LIMIT,
                               description="requests served at once by each worker process of hopper serve; more "
                                           "get 503 (at most the worker threads)")
    max_json_depth: int = Field(32, ge=2, le=200, description="JSON bodies nested deeper get 422 before parsing")
    body_timeout_seconds: float = Field(15.0, gt=0, le=600, description="a request's body must be in this long "
                                        "after the request arrived, else 408 (a client that sends headers and then "
                                        "stalls holds nothing beyond it)")
    max_per_client: int = Field(16, ge=1, description="requests one client address may hold at once, from its first "
                                "header to its answer's last byte, counted in the store for every worker process "
                                "together; more get 503. Clients on this machine (loopback, or its own addresses) "
                                "and the token's holders are not capped")
    trusted_proxies: Annotated[list[str], NoDecode] = Field(
        default_factory=list, description="addresses (comma-separated) of reverse proxies whose X-Forwarded-For "
                                          "names the client; from any other address the header is ignored (default: "
                                          "none, so a client cannot choose the address it is limited as)")
    allowed_hosts: Annotated[list[str], NoDecode] = Field(
        default_factory=lambda: ["localhost", "127.0.0.1"],
        description="Host headers the API answers (comma-separated; '*' for any); others get 400, so no "
                    "response can carry a Host the client made up")
    plan_rate_limit: str | None = Field("60/minute", description="requests of each computing kind (plans, /control, "
                                        "figures, executions and benchmarks, CSV exports, /stats, logins) one client "
                                        "address on another machine may make without the token (the limits library's "
                                        "notation, e.g. 60/minute); clients on this machine (loopback, or its own "
                                        "addresses) are not limited; none: no limit")
    failed_auth_limit: str | None = Field("10/minute", description="wrong tokens (a bearer header or a login) one "
                                          "client address may send, from any machine, before 429 (the limits "
                                          "library's notation); none: no limit")
    plan_log_max: int = Field(10_000, ge=0, description="anonymous plans kept in the plan log; the oldest go "
                                                        "beyond it (plans that were executed are kept)")
    plan_log_max_bytes: int = Field(256 * 2**20, ge=0, description="bytes the anonymous plans of the plan log may "
                                    "weigh in all (their requests and answers as stored, trees included); the "
                                    "oldest go beyond it, whatever HOPPER_PLAN_LOG_MAX allows (plans that were "
                                    "executed are kept and not weighed)")
    plan_tree_max_nodes: int = Field(2000, ge=0, description="the most tree nodes a plan stores (with include_tree)")
    max_exports: int = Field(4, ge=1, description="CSV exports streamed at once; more get 503")
    figure_cache_bytes: int = Field(64 * 2**20, ge=0, description="bytes of drawn figures and animations each "
                                                                  "API process keeps (the least recently used "
                                                                  "go first beyond it; 0: none kept)")

    @field_validator("allowed_hosts", "trusted_proxies", mode="before")
    @classmethod
    def _comma_separated(cls, v):
        return [h.strip() for h in v.split(",") if h.strip()] if isinstance(v, str) else v

    @field_validator("api_token")
    @classmethod
    def _not_empty(cls, v):
        if v is not None and not v.get_secret_value().strip():
            raise ValueError(f"HOPPER_API_TOKEN is empty: anyone could log in with it. {MAKE_A_TOKEN}, or unset it")
        return v

    @field_validator("plan_rate_limit", "failed_auth_limit")
    @classmethod
    def _rate(cls, v):
        if v is None or v.strip().lower() in ("", "none"):
            return None
        from limits import parse

        parse(v)  # ValueError names a malformed limit
        return v



def load_settings(**values) -> Settings:
    """Settings from the environment, with the given values (flags the user gave; None: not given)
    taking precedence. pydantic.ValidationError names the field of a bad value."""
    return Settings(**{k: v for k, v in values.items() if v is not None})
