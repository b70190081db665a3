"""Executing a plan on a plant: the paper's feedback at work, against pushes and model error.

A trial rolls a plan out on the plant (the accurate reference path by default, its m, k, l0
scaled by the given factors), adding a seeded push to the apex state before every step:
delta = sigma (s1 xi1, s2 xi2), xi ~ N(0, I), so sigma = 1 is a push to the edge of a region of
attraction. The controllers:

- feedback: the policy at the measured state, towards the step's fixed point (the paper's method);
- open-loop: the planned controls, replayed;
- replan: feedback, and when the measured state has left the region of attraction of the step's
  fixed point (V > c), a new plan from there to the goal, within a time budget.

After the planned steps each controller holds the goal's limit cycle for up to `hold` steps (the
policy towards the goal; open loop: the cycle's passive control) while V(x; goal) > GOAL_V. A trial
succeeds when V(x; goal) <= GOAL_V at the end of the plan; it is reported separately at the end of
the holding steps. A step that fails, or a push that throws the state out of the box or below l0,
ends the trial as a failure with its reason.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, Field

from service.planning.goal import GOAL_V
from service.planning.result import PlanResult
from service.planning.rrt import PlannerConfig, RRTPlanner
from service.planning.space import DEFAULT_BOX, StateValidity
from service.planning.termination import Termination
from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov, Propagator, StepStatus

CONTROLLERS = ("feedback", "open-loop", "replan")
PLANTS = ("reference", "fast")
#: The reference plant's tolerance: 1e-10 keeps it within ~1e-11 of the 1e-12 reference path (measured)
#: at half its cost; the plant stands for a robot, model errors of 10 % are what it is for.
PLANT_RTOL = 1e-10
#: Replans a trial may make, and each one's time budget.
MAX_REPLANS = 10
REPLAN_BUDGET_MS = 200.0
REPLAN_SLACK = 1e-6


@dataclass(frozen=True)
class Plant:
    """The robot a plan runs on: a model of it, possibly not the one the plan was made with."""

    method: str = "reference"
    mass_factor: float = 1.0
    stiffness_factor: float = 1.0
    leg_factor: float = 1.0

    def __post_init__(self) -> None:
        if self.method not in PLANTS:
            raise ValueError(f"plant must be one of {PLANTS}, got {self.method!r}")

    @property
    def params(self) -> HopperParams:
        p = DEFAULT_PARAMS
        return HopperParams(m=p.m * self.mass_factor, g=p.g, l0=p.l0 * self.leg_factor, k=p.k * self.stiffness_factor,
                            eps=p.eps, t_max=p.t_max)

    def propagator(self) -> Propagator:
        return Propagator(self.params, method=self.method, rtol=PLANT_RTOL if self.method == "reference" else None)


class ExecutedStep(BaseModel):
    phase: str = Field(description="plan or hold")
    state: tuple[float, float] = Field(description="the apex state the step starts from, after its push")
    push: tuple[float, float]
    fixed_point: tuple[float, float] = Field(description="the limit cycle the controller steers towards")
    control: tuple[float, float, float]
    next_state: tuple[float, float] | None = None
    v_before: float = Field(description="V(state; fixed_point)")
    v_next: float | None = Field(None, description="V(next_state; fixed_point)")
    v_goal: float | None = Field(None, description="V(next_state; goal)")


class Trial(BaseModel):
    index: int
    success: bool = Field(description="V(x; goal) <= 0.1 at the end of the plan")
    success_after_hold: bool = Field(description="... at the end of the holding steps")
    reason: str = Field("", description="why the trial ended early, if it did")
    steps: int = Field(description="steps taken, the holding ones included")
    replans: int = 0
    v_goal: float | None = Field(None, description="V(x; goal) at the end of the plan")
    v_goal_after_hold: float | None = None
    largest_v: float | None = Field(None, description="the largest V(next_state; fixed_point) of the trial")
    records: list[ExecutedStep]


class ExecutionSummary(BaseModel):
    controller: str
    trials: int
    success_rate: float
    success_after_hold_rate: float
    median_steps: float
    largest_v: float | None
    mean_replans: float
    failures: dict[str, int] = Field(description="trials that ended early, by reason")
    elapsed_s: float


def push_of(rng: np.random.Generator, sigma: float, lyapunov: OrbitalLyapunov) -> tuple[float, float]:
    """delta = sigma (s1 xi1, s2 xi2), xi ~ N(0, I): sigma in ellipse units."""
    xi = rng.standard_normal(2)
    return (sigma * lyapunov.s1 * float(xi[0]), sigma * lyapunov.s2 * float(xi[1]))


class Executor:
    """Runs trials of one plan. `policy` is the plan's (the feedback controllers call it)."""

    def __init__(self, policy, plan: PlanResult, start, goal, *, controller: str = "feedback",
                 plant: Plant = Plant(), push_sigma: float = 0.0, hold: int = 3,
                 lyapunov: OrbitalLyapunov = OrbitalLyapunov(), replan_budget_ms: float = REPLAN_BUDGET_MS,
                 planner_config: PlannerConfig | None = None):
        if controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
        self.policy = policy
        self.plan = plan
        self.start = (float(start[0]), float(start[1]))
        self.goal = (float(goal[0]), float(goal[1]))
        self.controller = controller
        self.plant = plant
        self.propagator = plant.propagator()
        self.push_sigma = float(push_sigma)
        self.hold = int(hold)
        self.lyapunov = lyapunov
        self.valid = StateValidity(DEFAULT_BOX, plant.params.l0)
        self.replan_budget_ms = replan_budget_ms
        # Replan when the measured state has left the funnel the plan composed: V > c scaled by the
        # planner's roa_scale (the paper's construction, roa_scale 1: the region of attraction). A plan's
        # states lie on that level exactly, so the plant's 1e-8 from the planner's model must not count.
        self.replan_v = lyapunov.c * (planner_config or PlannerConfig()).variant.roa_scale * (1 + REPLAN_SLACK)
        # the replans are made the way the plan was
        self._planner = RRTPlanner(policy, lyapunov=lyapunov, config=planner_config or PlannerConfig()) \
            if controller == "replan" else None
        self._goal_cycle = None

    def _goal_control(self) -> tuple[float, float, float]:
        """The goal cycle's passive control (theta*, 0, 0): what open loop holds it with."""
        if self._goal_cycle is None:
            from workers.model import NoLimitCycleError, find_limit_cycle

            try:
                self._goal_cycle = find_limit_cycle(*self.goal).control
            except NoLimitCycleError:
                self._goal_cycle = tuple(self.plan.steps[-1].control) if self.plan.steps else (0.0, 0.0, 0.0)
        return self._goal_cycle

    def _control(self, fixed_point, x) -> tuple[float, float, float]:
        u = self.policy(np.asarray(fixed_point, float), np.asarray(x, float))[0]
        return (float(u[0]), float(u[1]), float(u[2]))

    def trial(self, index: int, seed: int) -> Trial:
        rng = np.random.default_rng([seed, index])
        L = self.lyapunov
        steps = [(s.fixed_point, s.control) for s in self.plan.steps]
        x = self.start
        records: list[ExecutedStep] = []
        replans, k, reason = 0, 0, ""
        v_goal_plan = None

        def take(phase: str, fixed_point, u, x_meas, push) -> tuple[float, float] | None:
            nonlocal reason
            nxt, status = self.propagator.propagate(x_meas, u)
            rec = ExecutedStep(phase=phase, state=x_meas, push=push, fixed_point=tuple(fixed_point), control=u,
                               v_before=L.at(x_meas, fixed_point))
            if status != StepStatus.OK:
                reason = f"step {len(records) + 1} failed: {status.reason}"
                records.append(rec)
                return None
            rec.next_state, rec.v_next, rec.v_goal = nxt, L.at(nxt, fixed_point), L.at(nxt, self.goal)
            records.append(rec)
            return nxt

        def pushed(x_now):
            nonlocal reason
            push = push_of(rng, self.push_sigma, L) if self.push_sigma > 0 else (0.0, 0.0)
            x_meas = (x_now[0] + push[0], x_now[1] + push[1])
            if not self.valid(x_meas):
                reason = f"pushed to {self.valid.explain(x_meas)}"
                return None, push
            return x_meas, push

        while k < len(steps):
            x_meas, push = pushed(x)
            if x_meas is None:
                break
            fixed_point, planned = steps[k]
            if self.controller == "replan" and L.at(x_meas, fixed_point) > self.replan_v and replans < MAX_REPLANS:
                if L.at(x_meas, self.goal) <= GOAL_V:
                    x = x_meas
                    steps = steps[:k]  # pushed into the goal region: nothing left to do
                    break
                new = self._planner.plan(x_meas, self.goal, seed=int(rng.integers(1 << 31)), include_tree=False,
                                         termination=Termination(max_nodes=1000, time_budget_ms=self.replan_budget_ms))
                replans += 1
                if new.found and new.steps:
                    steps = steps[:k] + [(s.fixed_point, s.control) for s in new.steps]
                    fixed_point = steps[k][0]
            u = planned if self.controller == "open-loop" else self._control(fixed_point, x_meas)
            nxt = take("plan", fixed_point, u, x_meas, push)
            if nxt is None:
                break
            x, k = nxt, k + 1
        ended = bool(reason)
        if not ended:
            v_goal_plan = L.at(x, self.goal)
            for _ in range(self.hold):
                if L.at(x, self.goal) <= GOAL_V:
                    break
                x_meas, push = pushed(x)
                if x_meas is None:
                    break
                u = self._goal_control() if self.controller == "open-loop" else self._control(self.goal, x_meas)
                nxt = take("hold", self.goal, u, x_meas, push)
                if nxt is None:
                    break
                x = nxt
        v_after = L.at(x, self.goal) if not reason else None
        vs = [r.v_next for r in records if r.v_next is not None]
        return Trial(index=index, success=bool(v_goal_plan is not None and v_goal_plan <= GOAL_V),
                     success_after_hold=bool(v_after is not None and v_after <= GOAL_V), reason=reason,
                     steps=len(records), replans=replans, v_goal=v_goal_plan, v_goal_after_hold=v_after,
                     largest_v=max(vs) if vs else None, records=records)

    def run(self, trials: int, seed: int = 0) -> tuple[ExecutionSummary, list[Trial]]:
        t0 = time.perf_counter()
        results = [self.trial(i, seed) for i in range(trials)]
        failures: dict[str, int] = {}
        for r in results:
            if r.reason:
                key = r.reason.split(": ", 1)[0] if r.reason.startswith("step") else r.reason.split(" (")[0]
                key = "a step failed" if key.startswith("step") else "pushed out of the valid states"
                failures[key] = failures.get(key, 0) + 1
        vs = [r.largest_v for r in results if r.largest_v is not None]
        summary = ExecutionSummary(
            controller=self.controller, trials=trials,
            success_rate=float(np.mean([r.success for r in results])) if results else math.nan,
            success_after_hold_rate=float(np.mean([r.success_after_hold for r in results])) if results else math.nan,
            median_steps=float(np.median([r.steps for r in results])) if results else math.nan,
            largest_v=max(vs) if vs else None, mean_replans=float(np.mean([r.replans for r in results])) if results
            else 0.0, failures=failures, elapsed_s=time.perf_counter() - t0)
        return summary, results
