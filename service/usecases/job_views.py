"""What the use cases answer about jobs: views built from the store's records (never copied field by field)."""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator, BaseModel, Field

from db.records import JobKind, JobRecord, JobStatus
from db.store import FixedPointSummary
from service.usecases.fields import Page, view_of

#: Parameters that name the server's own files: stored with the job, never shown to a client.
SERVER_ONLY = ("checkpoint_dir",)


def _public(parameters: dict) -> dict:
    return {k: v for k, v in parameters.items() if k not in SERVER_ONLY}


#: A job as stored (less SERVER_ONLY), with its progress (n_done / n_total).
JobView = view_of(JobRecord, "JobView", doc="A job: its parameters, status, counters and outcome.",
                  parameters=(Annotated[dict, AfterValidator(_public)], ...),
                  n_infeasible=(int, Field(description="rows done but infeasible")),
                  progress=(float, Field(description="n_done / n_total")))

#: One fixed point of an optimisation job, and the paper's figures beside it on the paper's grid.
FixedPointReport = view_of(FixedPointSummary, "FixedPointReport",
                           doc="One fixed point of a job: initial conditions, feasible ones, their mean MCOT, "
                               "solver seconds (and the paper's share and MCOT on its grid).",
                           paper_feasible=(float | None, None), paper_mean_mcot=(float | None, None))


class PaperComparison(BaseModel):
    """Our optimisation table beside the paper authors' (only for a job on the paper's grid)."""

    off_fixed_point: int
    feasible_off_fixed_point: float
    paper_feasible_off_fixed_point: float
    both_solved: int
    mcot_within_0p5pct: float
    mcot_ratio_median: float
    mcot_ratio_max: float
    paper_seconds: float


class JobReport(JobView):
    """A job, and for an optimisation its summary per fixed point (and the paper's figures beside it)."""

    fixed_points: list[FixedPointReport] = Field(default_factory=list)
    paper: PaperComparison | None = None
    solve_time: float = Field(0.0, description="solver seconds summed over the workers")


class JobAccepted(BaseModel):
    job_id: int
    status: JobStatus
    kind: JobKind
    n_total: int


class Deleted(BaseModel):
    job_id: int
    samples_deleted: int


JobsPage = Page[JobView]
