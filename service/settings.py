"""The service's settings, read from the environment (one class, as the FastAPI template does)."""

from __future__ import annotations

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="HOPPER_", extra="ignore")

    database_url: str = "sqlite:///hopper.db"
    ray_address: str | None = Field(default=None, validation_alias=AliasChoices("RAY_ADDRESS", "HOPPER_RAY_ADDRESS"))
    ray_num_cpus: int | None = None  # CPUs of a local Ray cluster when no address is given
    checkpoint_dir: str = "checkpoints"
    run_jobs: bool = True  # hand submitted jobs to Ray from this process
    job_poll_seconds: float = 1.0
    stale_job_seconds: float = 300.0  # a running job with no progress for this long is resumed
    plan_time_budget_ms: float = 5000.0
