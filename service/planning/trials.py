"""What an execution records: each step (ExecutedStep), each trial (Trial), what the trials add up to
(ExecutionSummary), and the push before a step (push_of). service/planning/execution.py runs them."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, Field

from workers.model import OrbitalLyapunov
from workers.online import OnlineOutcome, outcomes_described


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
    decay_met: bool | None = Field(None, description="V(next_state; fixed_point) <= (1 - alpha) V(state; fixed_point)")
    solve_ms: float | None = Field(None, description="the controller's time for this step's control (ms)")
    fallback: bool | None = Field(None, description="online: no control met the decay bound; the one with the "
                                  "smallest V(next_state) was applied (none for controllers that do not solve)")
    online_target: OnlineOutcome | None = Field(None, description=f"online: the decay the control met "
                                                f"({outcomes_described()})")
    estimate: dict[str, float] | None = Field(None, description="online-adaptive: the plant's mass, stiffness and leg "
                                              "factors as estimated when this step's control was chosen")


class Trial(BaseModel):
    index: int
    success: bool = Field(description="V(x; goal) <= 0.1 at the end of the plan")
    success_after_hold: bool = Field(description="... at the end of the holding steps")
    reason: str = Field("", description="why the trial ended early, if it did")
    steps: int = Field(description="steps taken, the holding ones included")
    replans: int = 0
    estimate: dict[str, float] | None = Field(None, description="online-adaptive: the final estimate of the plant's "
                                              "mass, stiffness and leg factors")
    v_goal: float | None = Field(None, description="V(x; goal) at the end of the plan")
    v_goal_after_hold: float | None = None
    largest_v: float | None = Field(None, description="the largest V(next_state; fixed_point) of the trial")
    end_state: tuple[float, float] | None = Field(None, description="where a push threw the state out of the valid "
                                                  "states, when one did (the trial ended there)")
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
    solve_ms_median: float | None = Field(None, description="the controller's time per step (ms), median over steps")
    solve_ms_p99: float | None = Field(None, description="... its 99th percentile")
    fallback_steps: int = Field(0, description="steps where no control met the decay bound (online)")


#: A summary's failures key as people read it (the CLI's and the pages' summaries; JSON keeps the key): a terrain
#: step's kind (workers.model.terrain_step: tripped, missed, off the end, a flat StepStatus's name) read as
#: identifiers (hit_ground) beside the others' phrases.
FAILURE_LABELS = {
    "tripped": "tripped on a riser",
    "missed": "missed the ground over a gap",
    "off the end": "ran off the terrain's end",
    "apex_below_touchdown": "apex below the touchdown height",
    "hit_ground": "the body hit the ground",
    "no_midstance": "no mid-stance",
    "no_takeoff": "no take-off",
    "no_upward_velocity": "took off without upward velocity",
}


def failure_label(key: str) -> str:
    """A failures key as people read it; the phrases (pushed out of the valid states, step limit, ...) as they are."""
    return FAILURE_LABELS.get(key, key)


def failures_described(failures: dict[str, int]) -> str:
    """A summary's failures as one line for people ("the body hit the ground: 2, ..."); "" for none."""
    return ", ".join(f"{failure_label(k)}: {n}" for k, n in failures.items())


def push_of(rng: np.random.Generator, sigma: float, lyapunov: OrbitalLyapunov) -> tuple[float, float]:
    """delta = sigma (s1 xi1, s2 xi2), xi ~ N(0, I): sigma in ellipse units (the robot's: its lyapunov's s1, s2)."""
    xi = rng.standard_normal(2)
    return (sigma * lyapunov.s1 * float(xi[0]), sigma * lyapunov.s2 * float(xi[1]))
