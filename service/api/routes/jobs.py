from typing import Annotated

from fastapi import APIRouter, Query, Request

from service.api.deps import ContextDep, for_reader, page_for_reader
from service.api.errors import responses
from service.api.access import WRITE_ROUTE
from service.usecases import jobs
from service.usecases.fields import Id

router = APIRouter(prefix="/jobs", tags=["jobs"])


def _accepted(j: jobs.JobView) -> jobs.JobAccepted:
    return jobs.JobAccepted(job_id=j.id, status=j.status, kind=j.kind, n_total=j.n_total)


@router.post("/optimise", status_code=202, response_model=jobs.JobAccepted, responses=responses(404, 409, 413, 422, 503),
             **WRITE_ROUTE,
             summary="Queue an optimisation job (run on Ray; poll GET /jobs/{id})")
def submit_optimise(req: jobs.OptimiseJobRequest, ctx: ContextDep) -> jobs.JobAccepted:
    return _accepted(jobs.submit_optimise(ctx, req))


@router.post("/train", status_code=202, response_model=jobs.JobAccepted, responses=responses(404, 409, 413, 422, 503),
             **WRITE_ROUTE,
             summary="Queue a training job (run on Ray)")
def submit_train(req: jobs.TrainJobRequest, ctx: ContextDep) -> jobs.JobAccepted:
    return _accepted(jobs.submit_train(ctx, req))


@router.post("/funnels", status_code=202, response_model=jobs.JobAccepted, responses=responses(404, 409, 413, 422, 503),
             **WRITE_ROUTE,
             summary="Queue a funnels job: c* per fixed point of a policy, verified on the reference path (Ray)")
def submit_funnels(req: jobs.FunnelsJobRequest, ctx: ContextDep) -> jobs.JobAccepted:
    return _accepted(jobs.submit_funnels(ctx, req))


@router.get("", response_model=jobs.JobsPage, responses=responses(404, 422), summary="Jobs, newest first")
def list_jobs(request: Request, ctx: ContextDep, query: Annotated[jobs.JobsQuery, Query()]) -> jobs.JobsPage:
    return page_for_reader(request, jobs.list_jobs(ctx, query))


@router.get("/{job_id:id}", response_model=jobs.JobReport, responses=responses(404, 422),
            summary="One job with its progress and, for an optimisation, its summary per fixed point")
def get_job(job_id: Id, request: Request, ctx: ContextDep) -> jobs.JobReport:
    return for_reader(request, jobs.job_report(ctx, job_id))


@router.post("/{job_id:id}/cancel", response_model=jobs.JobView, responses=responses(404, 409, 422),
             **WRITE_ROUTE,
             summary="Cancel a queued or running job: its tasks stop, its rows stay, it can be resumed")
def cancel_job(job_id: Id, ctx: ContextDep) -> jobs.JobView:
    return jobs.cancel_job(ctx, job_id)


@router.post("/{job_id:id}/resume", status_code=202, response_model=jobs.JobView, responses=responses(404, 409, 422),
             **WRITE_ROUTE,
             summary="Queue a cancelled or failed optimisation or funnels job again; stored results are not recomputed")
def resume_job(job_id: Id, ctx: ContextDep) -> jobs.JobView:
    return jobs.prepare_resume(ctx, job_id, queue=True)


@router.delete("/{job_id:id}", response_model=jobs.Deleted, responses=responses(404, 409, 422),
               **WRITE_ROUTE,
             summary="Delete a finished or cancelled job and its rows (one transaction)")
def delete_job(job_id: Id, ctx: ContextDep) -> jobs.Deleted:
    return jobs.delete_job(ctx, job_id)
