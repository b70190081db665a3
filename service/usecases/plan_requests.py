"""What a plan request may hold: the fields every planner takes (PlanFields) and the request of each planner's
options (RRTPlanRequest, SSTPlanRequest), the union on `planner` a body is read as (PlanRequest), and the one
mapping from a request to its planner's configuration (plan_configuration, over planner_config), for a plan and
for the replans of its executions alike."""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Literal

from pydantic import (BaseModel, ConfigDict, Discriminator, Field, RootModel, Tag, WithJsonSchema, field_validator,
                      model_validator)

from service.planning.objective import ObjectiveName
from service.planning.planners import (DEFAULT_PLANNER, PLANNERS, NoOptions, PlannerConfig, PlannerName, SSTOptions,
                                       planners_taking)
from service.planning.space import StateValidity, VerifiedFunnels
from service.usecases.errors import Conflict
from service.usecases.fields import Finite, Flag, JsonId, Pair, Seed, Whole, state_in
from service.usecases.robots import ROBOT_FIELD, RobotName
from service.usecases.terrains import TERRAIN_FIELD, TerrainRef
from workers.model.robot import DEFAULT_ROBOT, PAPER, PRESETS, Robot

#: The longest time budget a request may ask for (ms).
MAX_TIME_BUDGET_MS = 10_000.0
_VALID = StateValidity()


def apex_state(what: str):
    """A request field holding a valid planning state (its bounds in the schema); check it with valid_state."""
    return state_in(_VALID.box, _VALID.min_height, what)


def valid_state(v, robot: Robot = PAPER):
    """A field validator's body: the state, or ValueError saying why it is not a valid planning state of `robot`."""
    why = (_VALID if robot == PAPER else StateValidity.for_robot(robot)).explain(v)
    if why:
        raise ValueError(why)
    return v


#: An apex state on a terrain: (X m, xdot m/s, Y m).
Triple = tuple[Finite, Finite, Finite]
TERRAIN_START = {"type": "array", "minItems": 3, "maxItems": 3, "description": "with \"terrain\": the apex (X m, "
                 "xdot m/s, Y m), Y above the datum; its (xdot, Y - h(X)) inside the planning box, above the leg length "
                 "over the ground under X", "items": {"type": "number"}}
#: What a plan request's 422 also answers for a terrain (its schema cannot say: the ground is the terrain's).
TERRAIN_RULE = ("with \"terrain\": start is [X, xdot, Y] over ground, more than the leg length above the ground under "
                "X, its relative state (xdot, Y - h) in the planning box; goal_x not behind X nor beyond the end of the "
                "last ground of the terrain; the segments a terrain")


def _start_kind(v) -> str:
    return "terrain" if isinstance(v, (list, tuple)) and len(v) == 3 else "flat"


def or_terrain_start(flat):
    """A start field: the flat [xdot, y] (`flat`, with its schema) or, with a terrain, [X, xdot, Y]; read as the one
    its length says (an error is that one's: a NaN in [xdot, y] is not also a missing third number)."""
    schema = flat.__metadata__[-1].json_schema
    return Annotated[Annotated[Pair, Tag("flat")] | Annotated[Triple, Tag("terrain")], Discriminator(_start_kind),
                     WithJsonSchema({"anyOf": [schema, TERRAIN_START], "description": schema.get("description", "")})]


def robot_state(what: str):
    """A request field holding an apex state of the request's robot: inside its planning box, above its leg length
    (GET /robots/{name}: xdot_range, y_range, params.l0), which no schema of the field alone can state."""
    schema = {"type": "array", "minItems": 2, "maxItems": 2, "description": f"{what}, inside the robot's planning box "
              "(xdot_range x y_range) and above its leg length l0 (the paper's: [0, 7] m/s x (1, 2] m)",
              "prefixItems": [{"type": "number", "description": "apex velocity (m/s)"},
                              {"type": "number", "description": "apex height (m)"}]}
    return Annotated[Pair, WithJsonSchema(schema)]


Start = or_terrain_start(robot_state("apex state (xdot m/s, y m) to start from"))
Goal = robot_state("apex state (xdot m/s, y m) to reach")
#: What a plan request's 422 also answers (its schema cannot say: the box is the robot's).
STATE_RULE = "start or goal lies outside the robot's planning box or not above its leg length"


class PlanFields(BaseModel):
    """What every plan request holds; RRTPlanRequest and SSTPlanRequest add the options of their planners."""

    model_config = ConfigDict(extra="forbid")

    robot: RobotName = ROBOT_FIELD
    start: Start = Field(examples=[[2.0, 1.3]])
    goal: Goal = Field(examples=[[5.0, 1.3]])
    seed: Seed = 0
    max_nodes: Whole(ge=1, le=10_000) = Field(1000, description="N_p: nodes the tree may grow (besides the start)")
    planner: PlannerName = Field(DEFAULT_PLANNER, description="; ".join(f"{n}: {s.summary}" for n, s in PLANNERS.items()))
    time_budget_ms: Finite | None = Field(None, gt=0, le=MAX_TIME_BUDGET_MS,
                                         description="planning time before it answers time_budget_exceeded "
                                                     "(default HOPPER_PLAN_TIME_BUDGET_MS, 2 s)")
    max_step_v: Finite | None = Field(None, gt=0, le=100, description="reject steps that land at "
                                     "V(x_new; x_fixed) above this (default: keep every step, as the paper)")
    policy_id: JsonId | None = Field(None, description="the policy to plan with (default: the latest)")
    include_tree: Flag = Field(False, description="return the tree, and store it with the plan (at most "
                               "HOPPER_PLAN_TREE_MAX_NODES nodes, the first ones grown: a tree itself)")
    verify: Flag = Field(False, description="re-simulate the plan with the accurate reference path")
    clearance: Finite | None = Field(None, ge=0, le=3, description="ellipse units every apex state of the plan keeps "
                                  "from the box's edges and the ground (default: rrt-robust 0.9, the others 0); "
                                  "against pushes of sigma, about 2.3 sigma leaves 1 % per step")
    # sst's options, declared here so that every request lists its fields in one order (the stored request's)
    objective: None = None
    margin: bool = False
    funnels: Literal["assumed", "verified"] = Field(
        "assumed", description="assumed: every fixed point's funnel is V <= c = 1 (the paper); verified: V <= c* "
        "verified for the policy (GET /policies/{id}/funnels), each step's fixed point placed and the goal's "
        "funnel tested against it")
    terrain: TerrainRef | None = TERRAIN_FIELD
    goal_x: Finite | None = Field(None, description="with \"terrain\": the goal gait is reached at X >= goal_x (m), "
                                  "not behind the start's X nor beyond the end of the terrain's last ground (422 "
                                  "naming it); absent: anywhere")

    @field_validator("start", "goal")
    @classmethod
    def _valid_state(cls, v, info):
        if len(v) == 3:  # [X, xdot, Y]: checked against its terrain (terrains.check_terrain_start)
            return v
        # a preset's box is known here (its name is its numbers: service.usecases.robots); another robot's state is
        # checked against the stored robot by the use case (plans.check_states)
        robot = PRESETS.get(info.data.get("robot", DEFAULT_ROBOT))
        return v if robot is None else valid_state(v, robot)

    @model_validator(mode="after")
    def _start_fits_terrain(self):
        if self.terrain is None:
            if len(self.start) == 3:
                raise ValueError("start: [X, xdot, Y] is a start on a terrain: give \"terrain\", or start [xdot, y]")
            if self.goal_x is not None:
                raise ValueError("goal_x: a goal position needs a terrain (\"terrain\")")
        elif len(self.start) != 3:
            raise ValueError("start: on a terrain the start is [X, xdot, Y] (3 numbers)")
        return self


_SST_ONLY = "sst's option: with this planner only null (or absent), as requests before the planners' own options sent"


class RRTPlanRequest(PlanFields):
    """A plan with a planner of the rrt family, which takes no options of its own (its name is its composition)."""

    planner: Literal[planners_taking(NoOptions)] = Field(  # type: ignore[valid-type]
        DEFAULT_PLANNER, description=PlanFields.model_fields["planner"].description + " (absent: rrt-goal)")
    objective: None = Field(None, description=_SST_ONLY)
    margin: Literal[False] = Field(False, description=_SST_ONLY.replace("only null (or absent)", "only false"))

    @field_validator("objective", "margin", mode="before")
    @classmethod
    def _sst_only(cls, v, info):
        if v is not None and v is not False:
            keeps = " (rrt-robust keeps its margin always)" if info.field_name == "margin" else ""
            raise ValueError(f"{info.field_name} is an option of the sst planner{keeps}")
        return v


class SSTPlanRequest(PlanFields):
    """A plan with sst, and its options (SSTOptions)."""

    planner: Literal[planners_taking(SSTOptions)]  # type: ignore[valid-type]
    objective: ObjectiveName | None = Field(None, description=SSTOptions.model_fields["objective"].description +
                                            " (default energy)")
    margin: Flag = Field(False, description=SSTOptions.model_fields["margin"].description)


#: The model of each planner's requests.
PLAN_REQUESTS: dict[str, type[PlanFields]] = {**{n: RRTPlanRequest for n in planners_taking(NoOptions)},
                                              **{n: SSTPlanRequest for n in planners_taking(SSTOptions)}}
assert set(PLAN_REQUESTS) == set(PLANNERS), "every planner's options have a request model"


class PlanRequest(RootModel[Annotated[RRTPlanRequest | SSTPlanRequest, Field(discriminator="planner")]]):
    """A plan request body: a union on `planner` (without one: rrt-goal), so that an option of another planner is
    a 422 the schema states. Its root is the request of the planner named."""

    @model_validator(mode="wrap")
    @classmethod
    def _of_planner(cls, body, handler):
        # the request of the planner named (none: the default), checked by its own model: an error names the
        # field itself, as before the union (not the union's tag); an unknown planner is PlanFields' error
        if isinstance(body, dict):
            name = body.get("planner", DEFAULT_PLANNER)
            body = PLAN_REQUESTS.get(name if isinstance(name, str) else "", PlanFields).model_validate(body)
        return handler(body)


def plan_request(**fields) -> RRTPlanRequest | SSTPlanRequest:
    """A plan request from its fields, checked as a body is: the model of the planner named (rrt-goal's
    without one), so that an error names the field itself."""
    return PlanRequest.model_validate(fields).root


def planner_config(request: dict) -> PlannerConfig:
    """The planner configuration of a plan request (its fields, or a stored request's dict): the planner,
    its options (those given; the rest their defaults) and the space's limits (the box: the robot's, which the
    planner is built for)."""
    name = request.get("planner", DEFAULT_PLANNER)
    options = PLANNERS[name].options
    given = {k: request[k] for k in options.model_fields if request.get(k) is not None}
    return PlannerConfig(planner=name, max_step_v=request.get("max_step_v"), clearance=request.get("clearance"),
                         options=options(**given))


def verified_funnels(store, policy_id: int | None, *, why: str | None = None) -> VerifiedFunnels:
    """The policy's verified funnels in the store; Conflict (with what to run) when it has none, `why` before it."""
    rows = store.funnels.levels(policy_id) if policy_id is not None else []  # (xdot, y, c*)
    if not rows:
        raise Conflict(f"{why + ': ' if why else ''}policy {policy_id} has no verified funnels: run `hopper validate "
                       f"--funnels --policy {policy_id}` (or POST /jobs/funnels), or plan with \"funnels\": \"assumed\"")
    return VerifiedFunnels(points=tuple((a, b) for a, b, _ in rows), levels=tuple(c_star for *_, c_star in rows))


def funnels_record(funnels: VerifiedFunnels | None) -> dict | None:
    """The verified funnels a plan was made on, as stored with it: each fixed point and its c* (None: it planned on
    the assumed ones)."""
    return None if funnels is None else {"points": [list(p) for p in funnels.points], "c_star": list(funnels.levels)}


def plan_configuration(store, request: dict, policy_id: int | None, *, stored_funnels: dict | None = None,
                       plan_id: int | None = None) -> PlannerConfig:
    """The planner configuration of a plan request (its fields, or a stored plan's request): planner_config and,
    for "funnels": "verified", the funnels it plans on: those stored with the plan (`stored_funnels`, from
    funnels_record) when given, else the policy's in the store (a plan made before they were stored with it:
    Conflict, naming the plan, when the policy has none now)."""
    config = planner_config(request)
    if request.get("funnels") != "verified":
        return config
    if stored_funnels is not None:
        funnels = VerifiedFunnels(points=tuple(tuple(p) for p in stored_funnels["points"]),
                                  levels=tuple(stored_funnels["c_star"]))
    else:
        why = None if plan_id is None else f"plan {plan_id} was made on verified funnels, which its replans compose"
        funnels = verified_funnels(store, policy_id, why=why)
    return replace(config, funnels=funnels)
