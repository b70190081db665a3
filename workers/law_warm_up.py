"""What a terrain law loads before its decisions are timed: the compiled kernels once per process (warm_up), and the
limit cycles of the fixed points a trial will aim at (prepare_fixed_points), known before it starts: a plan's and
the goal's. A fixed point's cycle (theta* on the fast path) and the solver's hint of it cost some 3 ms each the
first time in a process; inside a decision they were 5-6 ms of its time at each new fixed point of a plan."""

from __future__ import annotations

import time

from workers.model.limit_cycle import NoLimitCycleError, fast_cycle_theta

_WARMED: list = []
#: The warm-up's gait, on the paper's box apart from the benches' (2, 1.3), which their trials prepare themselves.
WARM_UP_GAIT = (1.7, 1.25)


def warm_up(foothold_law) -> None:
    """Once per process: a few decisions of the paper's robot on flat ground by foothold_law (the FootholdLaw class:
    given, so that this module imports no law), so that the kernels a decision calls are loaded (numba's cache,
    about 0.5 s; compiled on a fresh checkout) before the first decision is timed."""
    if _WARMED:
        return
    _WARMED.append(True)
    from workers.model.terrain import flat

    law, fp = foothold_law(flat()), WARM_UP_GAIT
    for x in ((0.0, *fp), (0.0, fp[0] * 1.05, fp[1] * 1.02)):
        law.control_at(x, fp)
    law._preview((0.0, *fp), fp, law.footholds.intervals((0.0, *fp)), [], time.perf_counter(), 0)


def prepare_fixed_points(law, fixed_points) -> None:
    """The fast path's cycle of each fixed point (cached per process: fast_cycle_theta); one without a cycle is
    left to the decision."""
    for fp in dict.fromkeys((float(a), float(b)) for a, b in fixed_points):
        try:
            fast_cycle_theta(fp[0], fp[1], law.params)
        except NoLimitCycleError:
            pass
