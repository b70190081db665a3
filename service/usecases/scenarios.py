"""The paper's four planning scenarios, planned and verified, beside the paper's step counts."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from service.planning.planners import PlannerName
from service.usecases.context import Context
from service.usecases.fields import Id
from service.usecases.robots import ROBOT_FIELD, RobotName, require_robot


class ScenariosRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot: RobotName = ROBOT_FIELD
    seeds: int = Field(10, ge=1, le=1000, description="seeds 0..N-1 per scenario")
    planners: list[PlannerName] = Field(default_factory=lambda: ["rrt", "rrt-goal"], min_length=1)
    policy_id: Id | None = None


class ScenarioRow(BaseModel):
    planner: str
    start: tuple[float, float]
    goal: tuple[float, float]
    paper_steps: int
    n: int
    found: int
    verified: int | None
    median_steps: float | None
    min_steps: int | None
    max_steps: int | None
    median_ms: float | None


class ScenariosReport(BaseModel):
    policy_id: int | None
    seeds: int
    rows: list[ScenarioRow]


def run_paper_scenarios(ctx: Context, req: ScenariosRequest) -> ScenariosReport:
    from service.planning.scenarios import run_scenarios

    robot_id, robot = require_robot(ctx, req.robot)
    pol = ctx.policies.get(req.policy_id, robot_id=robot_id, robot_name=robot.name)
    # the paper's scenarios mapped onto the robot (service.planning.scenarios.scenarios_for)
    rows = run_scenarios(pol, planners=tuple(dict.fromkeys(req.planners)), seeds=range(req.seeds), robot=robot)
    return ScenariosReport(policy_id=pol.policy_id, seeds=req.seeds, rows=[ScenarioRow(**r) for r in rows])
