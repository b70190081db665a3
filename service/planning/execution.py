"""Executing a plan on a plant: the paper's feedback at work, against pushes and model error.

A trial rolls a plan out on the plant (the accurate reference path by default, the robot's m, k, l0
scaled by the given factors), adding a seeded push to the apex state before every step:
delta = sigma (s1 xi1, s2 xi2), xi ~ N(0, I) with the robot's own ellipse axes s1 (m/s) and s2 (m), so
sigma = 1 is a push to the edge of a region of attraction of any robot. The executor runs any Controller (controllers.py: a control law and how it follows the
plan) on any plant.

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
from typing import Callable

import numpy as np

from service.planning.controllers import Controller, StepTarget
from service.planning.goal import GOAL_V
from service.planning.result import PlanResult
from service.planning.space import PlanningBox, StateValidity
from service.planning.terrain_execution import terrain_trial
from service.planning.trials import ExecutedStep, ExecutionSummary, Trial, push_of  # noqa: F401 (their old home)
from workers.model import (PROPAGATORS, HopperParams, NoLimitCycleError, OrbitalLyapunov, StatePropagator,
                           StepStatus, find_limit_cycle, make_propagator)
from workers.model.robot import PAPER, Robot
from workers.model.terrain import Terrain

PLANTS = tuple(PROPAGATORS)
#: The reference plant's tolerance: 1e-10 keeps it within ~1e-11 of the 1e-12 reference path (measured)
#: at half its cost; the plant stands for a robot, model errors of 10 % are what it is for.
PLANT_OPTIONS = {"reference": {"rtol": 1e-10}, "fast": {}}


@dataclass(frozen=True)
class Plant:
    """The robot a plan runs on: a model of it (the robot's params scaled by the model-error factors), possibly not
    the one the plan was made with. Its integrator keeps the nominal robot's units (the fast path's step, the
    reference path's absolute tolerances) whatever the factors."""

    method: str = "reference"
    mass_factor: float = 1.0
    stiffness_factor: float = 1.0
    leg_factor: float = 1.0
    robot: Robot = PAPER
    #: The ground it runs on (workers.model.terrain.Terrain); None: flat ground, the flat model's state (xdot, y).
    terrain: Terrain | None = None

    def __post_init__(self) -> None:
        if self.method not in PLANTS:
            raise ValueError(f"plant must be one of {PLANTS}, got {self.method!r}")

    @property
    def params(self) -> HopperParams:
        p = self.robot.params
        return HopperParams(m=p.m * self.mass_factor, g=p.g, l0=p.l0 * self.leg_factor, k=p.k * self.stiffness_factor,
                            eps=p.eps, t_max=p.t_max)

    def propagator(self) -> StatePropagator:
        units = {"dt": self.robot.dt} if self.method == "fast" else {"units": self.robot.params}
        return make_propagator(self.method, self.params, **PLANT_OPTIONS[self.method], **units)

    def terrain_propagator(self):
        """The plant's step on its terrain (workers.model.terrain_step.TerrainPropagator over propagator())."""
        from workers.model.terrain_step import TerrainPropagator

        if self.terrain is None:
            raise ValueError("the plant has no terrain")
        return TerrainPropagator(self.propagator(), self.terrain)


class Executor:
    """Runs trials of one plan with a controller on a plant. The robot is the plant's (default the paper's): its
    ellipse (lyapunov, unless given) sets the pushes' units, its box the valid states, its model the hold's cycle."""

    def __init__(self, controller: Controller, plan: PlanResult, start, goal, *, plant: Plant = Plant(),
                 push_sigma: float = 0.0, hold: int = 3, lyapunov: OrbitalLyapunov | None = None,
                 goal_x: float | None = None):
        """On a plant with a terrain (service/planning/terrain_execution.py): start is the apex (X, xdot, Y), and
        goal_x, when given, the position beyond which the goal gait must be reached."""
        robot = plant.robot
        lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
        self.robot = robot
        self.controller = controller
        self.plan = plan
        self.terrain_plant = None if plant.terrain is None else plant.terrain_propagator()
        if self.terrain_plant is not None:
            if len(start) != 3:
                raise ValueError(f"on a terrain the start is the apex (X, xdot, Y), got {tuple(start)!r}")
            self.start3 = tuple(float(v) for v in start)
            start = (self.start3[1], self.start3[2] - float(plant.terrain.height_at(self.start3[0])))
        elif goal_x is not None:
            raise ValueError("a goal position goal_x needs a plant on a terrain")
        self.goal_x = None if goal_x is None else float(goal_x)
        self.start = (float(start[0]), float(start[1]))
        self.goal = (float(goal[0]), float(goal[1]))
        self.plant = plant
        self.propagator = plant.propagator()
        self.push_sigma = float(push_sigma)
        self.hold = int(hold)
        self.lyapunov = lyapunov
        self.valid = StateValidity(PlanningBox.for_robot(robot), plant.params.l0)
        self._hold_target = None
        # the cycles of the plan's fixed points and the goal's, found before the trials rather than in their decisions
        controller.prepare([tuple(s.fixed_point) for s in plan.steps] + [self.goal])

    def hold_target(self) -> StepTarget:
        """The goal's cycle and its passive control (theta*, 0, 0): what open loop holds it with."""
        if self._hold_target is None:
            try:
                u = find_limit_cycle(*self.goal, self.robot.params).control
            except NoLimitCycleError:
                u = tuple(self.plan.steps[-1].control) if self.plan.steps else (0.0, 0.0, 0.0)
            self._hold_target = StepTarget(self.goal, tuple(u))
        return self._hold_target

    def trial(self, index: int, seed: int) -> Trial:
        if self.terrain_plant is not None:
            return terrain_trial(self, index, seed)
        rng = np.random.default_rng([seed, index])
        L = self.lyapunov
        self.controller.start_trial(rng)
        targets = [StepTarget(tuple(s.fixed_point), tuple(s.control)) for s in self.plan.steps]
        x = self.start
        records: list[ExecutedStep] = []
        k, reason, end_state = 0, "", None
        v_goal_plan = None

        def take(phase: str, target: StepTarget, x_meas, push) -> tuple[float, float] | None:
            """One step of the controller's from the measured state; None (and the reason) when it fails."""
            nonlocal reason
            fixed_point = target.fixed_point
            t0 = time.perf_counter()
            u = tuple(float(v) for v in self.controller.control(x_meas, target))
            solve_ms = (time.perf_counter() - t0) * 1000.0
            step = self.propagator.propagate(x_meas, u)
            nxt, status = step.next_state, step.status
            rec = ExecutedStep(phase=phase, state=x_meas, push=push, fixed_point=tuple(fixed_point), control=u,
                               v_before=L.at(x_meas, fixed_point), solve_ms=solve_ms, **self.controller.step_record())
            records.append(rec)
            if status != StepStatus.OK:
                reason = f"step {len(records)} failed: {status.reason}"
                return None
            rec.next_state, rec.v_next, rec.v_goal = nxt, L.at(nxt, fixed_point), L.at(nxt, self.goal)
            rec.decay_met = bool(L.decay_holds(rec.v_next, rec.v_before))
            return nxt

        def pushed(x_now):
            nonlocal reason, end_state
            push = push_of(rng, self.push_sigma, L) if self.push_sigma > 0 else (0.0, 0.0)
            x_meas = (x_now[0] + push[0], x_now[1] + push[1])
            if not self.valid(x_meas):
                reason, end_state = f"pushed to {self.valid.explain(x_meas)}", x_meas
                return None, push
            return x_meas, push

        while k < len(targets):
            x_meas, push = pushed(x)
            if x_meas is None:
                break
            targets = self.controller.revise(x_meas, k, targets)
            if k >= len(targets):
                x = x_meas  # the controller has nothing left to do from here
                break
            nxt = take("plan", targets[k], x_meas, push)
            if nxt is None:
                break
            x, k = nxt, k + 1
        if not reason:
            v_goal_plan = L.at(x, self.goal)
            for _ in range(self.hold):
                if L.at(x, self.goal) <= GOAL_V:
                    break
                x_meas, push = pushed(x)
                if x_meas is None:
                    break
                nxt = take("hold", self.hold_target(), x_meas, push)
                if nxt is None:
                    break
                x = nxt
        v_after = L.at(x, self.goal) if not reason else None
        vs = [r.v_next for r in records if r.v_next is not None]
        return Trial(index=index, success=bool(v_goal_plan is not None and v_goal_plan <= GOAL_V),
                     success_after_hold=bool(v_after is not None and v_after <= GOAL_V), reason=reason,
                     steps=len(records), v_goal=v_goal_plan, v_goal_after_hold=v_after,
                     largest_v=max(vs) if vs else None, end_state=end_state, records=records,
                     **self.controller.record())

    def run(self, trials: int, seed: int = 0, *, on_trial: Callable[[int], None] | None = None
            ) -> tuple[ExecutionSummary, list[Trial]]:
        """The trials 0..trials-1 (each seeded by (seed, index): the same trials however they are
        run). on_trial(n_done) is called after each; an exception it raises stops the run."""
        t0 = time.perf_counter()
        results = []
        for i in range(trials):
            results.append(self.trial(i, seed))
            if on_trial is not None:
                on_trial(i + 1)
        return self.summary(results, elapsed_s=time.perf_counter() - t0), results

    def summary(self, results: list[Trial], *, elapsed_s: float) -> ExecutionSummary:
        """What the trials 0..n-1 (in order, wherever each was run) add up to."""
        trials = len(results)
        failures: dict[str, int] = {}
        for r in results:
            if getattr(r, "failure", None):  # on a terrain: tripped, missed, ...
                failures[r.failure] = failures.get(r.failure, 0) + 1
            elif r.reason:
                key = r.reason.split(": ", 1)[0] if r.reason.startswith("step") else r.reason.split(" (")[0]
                key = "a step failed" if key.startswith("step") else "pushed out of the valid states"
                failures[key] = failures.get(key, 0) + 1
        vs = [r.largest_v for r in results if r.largest_v is not None]
        ms = [s.solve_ms for r in results for s in r.records if s.solve_ms is not None]
        return ExecutionSummary(
            controller=self.controller.name, trials=trials,
            success_rate=float(np.mean([r.success for r in results])) if results else math.nan,
            success_after_hold_rate=float(np.mean([r.success_after_hold for r in results])) if results else math.nan,
            median_steps=float(np.median([r.steps for r in results])) if results else math.nan,
            largest_v=max(vs) if vs else None, mean_replans=float(np.mean([r.replans for r in results])) if results
            else 0.0, failures=failures, elapsed_s=elapsed_s,
            solve_ms_median=float(np.median(ms)) if ms else None,
            solve_ms_p99=float(np.percentile(ms, 99)) if ms else None,
            fallback_steps=sum(bool(s.fallback) for r in results for s in r.records))
