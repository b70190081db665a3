"""What a planner returns: typed, and the same shape the REST API and the plans table show."""

from __future__ import annotations

from pydantic import BaseModel, Field


class PlanStep(BaseModel):
    state: tuple[float, float] = Field(description="apex state x_k (xdot m/s, y m) the step starts from")
    fixed_point: tuple[float, float] = Field(description="the limit cycle x_fixed whose region the step aims into")
    control: tuple[float, float, float] = Field(description="(theta rad, P_c N, P_r N) from the policy")
    next_state: tuple[float, float] = Field(description="x_k+1 under the fast model")
    v_next: float = Field(description="V(next_state; fixed_point)")
    v_goal: float = Field(description="V(next_state; goal)")
    funnel_level: float | None = Field(None, description="the level of the fixed point's funnel the plan composed: "
                                       "c = 1 assumed, or c* verified for the policy")
    mcot: float | None = Field(None, description="the step's mechanical cost of transport (Eq. 8), fast model")
    distance_m: float | None = Field(None, description="the horizontal distance the step covers (m)")
    energy_j: float | None = Field(None, description="the step's mechanical energy, MCOT x m g x distance (J)")
    extrapolated: bool | None = Field(None, description="the fixed point lies outside the convex hull of those the "
                                      "policy was trained on and its funnel is not verified: the funnel there is "
                                      "extrapolated (None: the policy does not record where it was trained)")


class TreeNode(BaseModel):
    state: tuple[float, float]
    parent: int = Field(description="index of the parent node; -1 for the start")
    fixed_point: tuple[float, float] | None = None
    control: tuple[float, float, float] | None = None


class ClosestNode(BaseModel):
    state: tuple[float, float]
    v_goal: float
    n_steps: int = Field(description="steps from the start to this node")
    index: int | None = Field(None, description="its index in the tree")


class CostPoint(BaseModel):
    elapsed_ms: float = Field(description="when the plan of this cost was found, since planning began")
    cost: float = Field(description="its cost in the objective (J for energy, steps for steps)")
    n_steps: int
    energy_j: float


class PlanResult(BaseModel):
    found: bool
    status: str = Field(description="found, no_path, time_budget_exceeded, invalid_start or invalid_goal")
    message: str
    n_steps: int
    tree_size: int
    iterations: int = Field(0, description="iterations of Algorithm 1's loop")
    policy_id: int | None
    planner: str
    funnels: str = Field("assumed", description="the funnels composed: assumed (V <= c, the paper) or verified "
                         "(V <= c* of the policy, workers/funnels.py)")
    elapsed_ms: float
    planning_budget_ms: float | None = Field(None, description="the planning time the plan had when planning began "
                                             "(null: no limit): a request's time budget less the share kept for "
                                             "answering and the time spent waiting for a turn and loading")
    steps: list[PlanStep]
    largest_step_v: float | None = Field(
        default=None, description="largest V(next_state; fixed_point) over the steps: above c = 1 a step leaves "
                                  "its own funnel")
    closest: ClosestNode | None = Field(default=None, description="the node nearest the goal, when none reached it")
    energy_j: float | None = Field(None, description="the plan's mechanical energy, the sum of its steps' (J)")
    distance_m: float | None = Field(None, description="the horizontal distance the plan covers (m)")
    extrapolated_steps: int | None = Field(
        None, description="steps whose fixed point lies outside the hull of the fixed points the policy was trained "
                          "on and has no verified funnel: the funnel there is extrapolated (None: the policy does not "
                          "say where it was trained)")
    objective: str | None = Field(None, description="what an optimising planner (sst) minimised: energy or steps")
    first_cost: float | None = Field(None, description="sst: the cost of the first plan found")
    cost_history: list[CostPoint] | None = Field(None, description="sst: each improvement of the best plan, in order")
    tree: list[TreeNode] | None = None

    def stored(self, verification=None, tree_cap: int = 0) -> dict:
        """The answer as a plan's row keeps it (flat or terrain): the tree cut to `tree_cap` nodes, and its
        verification (service.planning.verify.Verification or a terrain one) when it was re-simulated."""
        out = self.model_dump(mode="json", exclude={"tree"})
        # a prefix of the nodes in the order they were grown is a tree (every parent comes before its children)
        out["tree"] = [n.model_dump(mode="json") for n in self.tree[:tree_cap]] if self.tree else None
        out["tree_truncated"] = bool(self.tree) and len(self.tree) > tree_cap
        out["verification"] = verification.model_dump(mode="json") if verification else None
        return out
