"""Validation of a policy as the paper's Fig. 5, beside the paper's own policy where it was measured."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from service.usecases.context import Context
from service.usecases.fields import Id, Pair
from service.usecases.robots import ROBOT_FIELD, RobotName, require_robot
from workers.model.robot import PAPER, paper_point_on
from workers.validate import DEFAULT_VALIDATION_POINTS


class ValidateRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot: RobotName = ROBOT_FIELD
    policy_id: Id | None = Field(None, description="default: the robot's latest policy; another robot's is a 409")
    fixed_points: list[Pair] | None = Field(None, min_length=1, max_length=100, description="default: the paper's "
                                            "(3.5, 1.3), (2, 1.7), (7, 1.3), mapped onto another robot")
    grid: tuple[int, int] = Field((11, 41), description="levels x angles")
    steps: int = Field(10, ge=0, le=1000, description="further steps on the same fixed point")

    def model_post_init(self, _ctx) -> None:
        if not (1 <= self.grid[0] <= 1000 and 1 <= self.grid[1] <= 1000):
            raise ValueError(f"grid must have 1-1000 levels and angles, got {self.grid[0]}x{self.grid[1]}")


class PaperFigures(BaseModel):
    n: int
    below_0_1: float
    below_0_3: float
    decreased: float
    max_v_next: float


class ValidationRow(BaseModel):
    fixed_point: tuple[float, float]
    n: int
    bins: list[float]
    below_0_1: float
    below_0_3: float
    decreased: float
    max_v_next: float
    failed_steps: int
    further_steps: int
    n_increasing: int
    v_final_median: float
    paper_policy: PaperFigures | None = Field(None, description="the paper's own policy on this cycle (Fig. 5)")


class ValidationReport(BaseModel):
    policy_id: int | None
    rows: list[ValidationRow]


def validation_rows(results, *, beside_paper: bool = True) -> list[ValidationRow]:
    """workers.validate.ValidationResult(s) with the paper's figures beside them where it has some (for the paper's
    hopper: `beside_paper`)."""
    from workers.reference_data import PAPER_POLICY_FIG5

    out = []
    for r in results:
        d = r if isinstance(r, dict) else r.as_dict()
        paper = PAPER_POLICY_FIG5.get(tuple(d["fixed_point"])) if beside_paper else None
        out.append(ValidationRow(**d, paper_policy=PaperFigures(**paper) if paper else None))
    return out


def validate_policy(ctx: Context, req: ValidateRequest) -> tuple[ValidationReport, list]:
    """Fig. 5 for the policy on each fixed point; also returns the raw results (for the plot)."""
    from workers.validate import policy_controller, validate_controller

    robot_id, robot = require_robot(ctx, req.robot)
    pol = ctx.policies.get(req.policy_id, robot_id=robot_id, robot_name=robot.name)
    points = req.fixed_points or [paper_point_on(x, robot) if robot != PAPER else x for x in DEFAULT_VALIDATION_POINTS]
    results = [validate_controller(policy_controller(pol), fp, grid=req.grid, steps=req.steps, robot=robot)
               for fp in points]
    rows = validation_rows(results) if robot == PAPER else validation_rows(results, beside_paper=False)
    return ValidationReport(policy_id=pol.policy_id, rows=rows), results


def validation_figure(report_results, path, *, policy_id, grid) -> None:
    """Fig. 5 for the results, the paper's own policy beside ours where the paper measured it."""
    from workers.reference_data.compare import paper_policy_fig5_bins
    from workers.validate import plot_fig5

    plot_fig5(report_results, path, title=f"policy {policy_id}: V(x_k+1) after one step", grid=grid,
              paper=paper_policy_fig5_bins())
