from fastapi import APIRouter, HTTPException, Query

from db.store import isoformat
from service.api.deps import StoreDep
from service.api.schemas import Job, JobAccepted, OptimiseJobRequest, TrainJobRequest

router = APIRouter(prefix="/jobs", tags=["jobs"])


def job_out(job: dict) -> dict:
    out = {k: isoformat(v) for k, v in job.items()}
    out["progress"] = job["n_done"] / job["n_total"] if job["n_total"] else 0.0
    return out


@router.post("/optimise", status_code=202, response_model=JobAccepted,
             summary="Queue an optimisation job (run on Ray; poll GET /jobs/{id})")
def submit_optimise(req: OptimiseJobRequest, store: StoreDep) -> dict:
    from workers.jobspec import build_optimise_spec

    try:
        spec = build_optimise_spec(paper=req.paper, fixed_points=req.fixed_points, grid=req.grid, levels=req.levels,
                                   random=req.random, seed=req.seed, alpha=req.alpha, max_force=req.max_force,
                                   chunk_size=req.chunk_size)
    except ValueError as exc:
        raise HTTPException(status_code=422, detail=str(exc)) from None
    job = store.create_job(kind="optimise", parameters=spec.as_dict(), n_total=spec.n_total)
    return {"job_id": job["id"], "status": job["status"], "kind": "optimise"}


@router.post("/train", status_code=202, response_model=JobAccepted, summary="Queue a training job (run on Ray)")
def submit_train(req: TrainJobRequest, store: StoreDep) -> dict:
    for j in req.job_ids:
        job = store.get_job(j)
        if job is None or job["kind"] != "optimise":
            raise HTTPException(status_code=422, detail=f"no optimisation job with id {j}")
    from workers.jobspec import TrainConfig

    cfg = TrainConfig(seed=req.seed, epochs=req.epochs, ensemble=req.ensemble)
    job = store.create_job(kind="train", n_total=1, parameters={"job_ids": req.job_ids, "config": cfg.as_dict()})
    return {"job_id": job["id"], "status": job["status"], "kind": "train"}


@router.get("", response_model=list[Job], summary="Jobs, newest first")
def list_jobs(store: StoreDep, limit: int = Query(100, ge=1, le=1000)) -> list[dict]:
    return [job_out(j) for j in store.list_jobs(limit=limit)]


@router.get("/{job_id}", response_model=Job, summary="One job with its progress")
def get_job(job_id: int, store: StoreDep) -> dict:
    job = store.get_job(job_id)
    if job is None:
        raise HTTPException(status_code=404, detail=f"no job with id {job_id}")
    return job_out(job)
