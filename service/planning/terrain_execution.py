"""Executing on a terrain: the executor's trial when its plant stands on a terrain (Plant.terrain).

The plant is the terrain step (workers/model/terrain_step.py) over the plant's own propagator (its params with
the model error, as on flat ground). The state at an apex is (X, xdot, Y); a push moves (xdot, Y) as on flat
ground, sigma in the robot's ellipse units. What a controller measures of it:

- a controller whose law sees the terrain (workers/terrain_control.py: online-foothold, nmpc) gets the apex
  (X, xdot, Y) itself, and the step's target with the next one (the plan's next step's; the goal's hold after
  the plan's last): nmpc's second step aims at it;
- every other (policy, open-loop, replan, online, ...) the flat model's state (xdot, Y - h), h the height of
  the ground it last stood on (its last foothold; at the start the ground under the body). That relative state
  is the one recorded as `state`, checked for validity (the box, above l0) and measured against the goal. A
  flat law then chooses its control at the state over the foothold that control lands on (iterated as a terrain
  plan's SELECT_INPUT: Controller.control_over_foothold), as the plan chose its controls; built `blind`
  (bench.terrain's baseline, the paper's method) it chooses at the state over the last foothold.

A step whose toe trips, misses or runs off the end of the ground ends the trial as a failure with the descent's
reason (`failure` "tripped", "missed" or "off the end"; a flat step's failure with its status); a push out of the
valid states: "pushed out of the valid states", the flat summary's name. After the plan's steps the goal's cycle is held. With a
goal position goal_x, a trial succeeds when an apex at X >= goal_x has V(x; goal) <= GOAL_V relative to the
ground it stood on, holding for at most max_steps steps in all; without one (None), as on flat ground: success
at the plan's end, up to `hold` steps more. On the terrain `flat` without a goal position a trial is the flat
executor's, number for number.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydantic import Field

from service.planning.controllers import StepTarget
from service.planning.goal import GOAL_V
from service.planning.trials import ExecutedStep, Trial, push_of
from workers.model.terrain_step import TerrainPropagator

#: At most this many steps in a trial with a goal position (a 20 m course takes about 20).
MAX_STEPS = 200


class TerrainStep(ExecutedStep):
    apex: tuple[float, float, float] = Field(description="the apex (X, xdot, Y) the step starts from, after its push")
    next_apex: tuple[float, float, float] | None = None
    foothold: tuple[float, float] | None = Field(None, description="(x, h) where the toe landed")
    energy: float | None = Field(None, description="the step's energy (J): spring, P_c and P_r")
    law_mode: str | None = Field(None, description="a terrain law: how it chose (solved, preview, no foothold)")


class TerrainTrial(Trial):
    failure: str | None = Field(None, description="why the trial failed, the summary's failures key: the failed "
                                "step's kind (tripped, missed, off the end, a flat step's status), 'pushed out of the "
                                "valid states', 'left the valid states', 'start over a gap' or 'step limit'")
    start_x: float
    end_x: float = Field(description="X at the last apex reached")
    energy: float = Field(0.0, description="the trial's energy (J), every step's")
    goal_x: float | None = None
    records: list[TerrainStep]  # declared again: pydantic serialises a field by its declared type

    @property
    def distance(self) -> float:
        return self.end_x - self.start_x


def terrain_trial(ex, index: int, seed: int) -> TerrainTrial:
    """One trial of the Executor `ex` (whose plant has a terrain) from its start (X, xdot, Y)."""
    rng = np.random.default_rng([seed, index])
    L, controller = ex.lyapunov, ex.controller
    plant: TerrainPropagator = ex.terrain_plant
    controller.start_trial(rng)
    targets = [StepTarget(tuple(s.fixed_point), tuple(s.control)) for s in ex.plan.steps]
    s = ex.start3
    h = float(plant.terrain.height_at(s[0]))
    records: list[TerrainStep] = []
    k, reason, failure, end_state, energy = 0, "", None, None, 0.0
    goal_x = ex.goal_x
    v_plan = None  # V(x; goal) when the plan's steps are done (the flat executor's v_goal)

    def reached(state3, h_ground) -> bool:
        rel = (state3[1], state3[2] - h_ground)
        return (goal_x is None or state3[0] >= goal_x) and L.at(rel, ex.goal) <= GOAL_V

    if math.isnan(h):
        reason, failure = f"the start X = {s[0]:g} lies over a gap", "start over a gap"
    holds, limit = 0, (ex.hold if goal_x is None else MAX_STEPS)
    while not reason:
        in_plan = k < len(targets)
        if not in_plan:
            if v_plan is None:
                v_plan = L.at((s[1], s[2] - h), ex.goal)
            if reached(s, h) or holds >= limit or (goal_x is not None and len(records) >= MAX_STEPS):
                if goal_x is not None and not reached(s, h):
                    reason, failure = f"{len(records)} steps without the goal gait beyond X = {goal_x:g}", "step limit"
                break
        push = push_of(rng, ex.push_sigma, L) if ex.push_sigma > 0 else (0.0, 0.0)
        apex = (s[0], s[1] + push[0], s[2] + push[1])
        x_meas = (apex[1], apex[2] - h)
        if not ex.valid(x_meas):  # a push, or a step (its apex relative to the ground it landed on)
            if push != (0.0, 0.0):
                reason, failure = f"pushed to {ex.valid.explain(x_meas)}", "pushed out of the valid states"
            else:
                reason, failure = f"left the valid states: {ex.valid.explain(x_meas)}", "left the valid states"
            end_state = x_meas
            break
        if in_plan:
            targets = controller.revise(x_meas, k, targets)
            if k >= len(targets):
                s = apex
                continue
        target = targets[k] if in_plan else ex.hold_target()
        # the step after this one's: the plan's next, the goal's hold after the plan's last (holding: the same)
        after = (targets[k + 1] if k + 1 < len(targets) else ex.hold_target()) if in_plan else None
        t0 = time.perf_counter()
        u = tuple(float(v) for v in controller.control_on(apex, x_meas, target, after))
        solve_ms = (time.perf_counter() - t0) * 1000.0
        out = plant.propagate(apex, u)
        fp = target.fixed_point
        rec = TerrainStep(phase="plan" if in_plan else "hold", state=x_meas, push=push, fixed_point=tuple(fp),
                          control=u, v_before=L.at(x_meas, fp), solve_ms=solve_ms, apex=apex,
                          foothold=out.foothold, **controller.step_record())
        records.append(rec)
        if not out.ok:
            reason, failure = f"step {len(records)} failed: {out.reason}", out.kind
            s = apex
            break
        h = float(out.foothold[1])
        s = out.next_state
        nxt = (s[1], s[2] - h)
        rec.next_state, rec.next_apex, rec.energy = nxt, s, float(out.energy)
        rec.v_next, rec.v_goal = L.at(nxt, fp), L.at(nxt, ex.goal)
        rec.decay_met = bool(L.decay_holds(rec.v_next, rec.v_before))
        energy += rec.energy
        if in_plan:
            k += 1
        else:
            holds += 1
    ok_end = not reason and reached(s, h)
    v_end = L.at((s[1], s[2] - h), ex.goal) if not reason else None
    if goal_x is None:  # as on flat ground: success at the plan's end
        success = v_plan is not None and v_plan <= GOAL_V
    else:
        success, v_plan = ok_end, v_end
    vs = [r.v_next for r in records if r.v_next is not None]
    return TerrainTrial(index=index, success=success, success_after_hold=ok_end, reason=reason, steps=len(records),
                        v_goal=v_plan, v_goal_after_hold=v_end, largest_v=max(vs) if vs else None,
                        end_state=end_state, records=records, failure=failure, start_x=ex.start3[0], end_x=s[0],
                        energy=energy, goal_x=goal_x, **controller.record())
