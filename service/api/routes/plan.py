from fastapi import APIRouter, HTTPException, Response

from service.api.deps import PoliciesDep, SettingsDep, StoreDep, latest_policy_or_503
from service.api.schemas import PlanRequest, PlanResponse
from service.planning.rrt import PlannerConfig, RRTPlanner, verify_plan
from service.planning.termination import Termination

router = APIRouter(tags=["plan"])


@router.post("/plan", response_model=PlanResponse, summary="Plan a gait transition with the latest policy (Algorithm 1)")
def plan(req: PlanRequest, store: StoreDep, policies: PoliciesDep, settings: SettingsDep) -> dict:
    policy = latest_policy_or_503(policies)
    planner = RRTPlanner(policy, config=PlannerConfig(planner=req.planner or "rrt-goal"))
    result = planner.plan(req.start, req.goal, seed=req.seed or 0, include_tree=req.include_tree,
                          termination=Termination(max_nodes=req.max_nodes, time_budget_ms=settings.plan_time_budget_ms))
    if req.verify and result["found"]:
        result["verification"] = verify_plan(result, req.start, req.goal)
    result["id"] = store.add_plan(request=req.model_dump(mode="json"), result=result, policy_id=policy.policy_id)
    return result


@router.get("/plans/{plan_id}", response_model=PlanResponse, summary="A logged plan")
def get_plan(plan_id: int, store: StoreDep) -> dict:
    row = store.get_plan(plan_id)
    if row is None:
        raise HTTPException(status_code=404, detail=f"no plan with id {plan_id}")
    return {**row["result"], "id": row["id"]}


@router.get("/plans/{plan_id}/figure.png", summary="The plan drawn like the paper's Fig. 6/7",
            response_class=Response, responses={200: {"content": {"image/png": {}}}})
def plan_figure(plan_id: int, store: StoreDep) -> Response:
    from service.planning.figure import plan_figure_png

    row = store.get_plan(plan_id)
    if row is None:
        raise HTTPException(status_code=404, detail=f"no plan with id {plan_id}")
    return Response(content=plan_figure_png(row["request"], row["result"]), media_type="image/png")
