"""The model's numba kernels compiled (or loaded) once, ahead of the work that needs them.

They are cache=True: a fresh checkout's first run writes them to __pycache__ beside the sources, and every
later process loads them (about 0.5 s) instead of compiling its own copy (about 22 s of CPU; over 60 s on a
loaded machine). `hopper serve` runs this in a process of its own at start (`python -m workers.kernels`), so
that the API's first online control or execution does not compile while its client waits, and the API's own
process never loads the solver; the test suite runs it before its workers start."""

from __future__ import annotations

import numpy as np


def compile_kernels() -> None:
    """Every kernel: the limit cycle's scan and steps, the trajectory optimisation's evaluation with exact and
    finite-difference gradients, the fast propagator's batches, serial and parallel, and the descent on a
    terrain, one and batched, and the admissible touchdown angles on it."""
    from workers.fanout import limit_cycle_task
    from workers.jobspec import OptimiseJobSpec
    from workers.sampler import GridSampler
    from workers.model import make_propagator
    from workers.trajopt import OptimiseSettings, solve_initial_conditions

    spec = OptimiseJobSpec(fixed_points=[(3.0, 1.5)], sampler=GridSampler(level_values=(0.0, 1.0), angles=2))
    cycle = limit_cycle_task((3.0, 1.5), spec.settings["params"])
    ic = spec.initial_conditions((3.0, 1.5))
    for gradients in ("exact", "fd"):
        settings = OptimiseSettings.from_dict({**spec.settings, "gradients": gradients})
        pick = [0, len(ic) - 1]  # the fixed point itself and one off it
        solve_initial_conditions((3.0, 1.5), cycle["theta_star"], ic.states[pick], settings, pick, ic.ic_level[pick],
                                 ic.angle_index[pick])
    fast = make_propagator("fast")
    states, controls = np.tile([3.0, 1.5], (4, 1)), np.tile([0.227, 0.0, 0.0], (4, 1))
    fast.batch(states, controls, parallel=False)
    fast.batch(states, controls, parallel=True)
    compile_terrain_kernels()


def compile_terrain_kernels() -> None:
    """The descent on a terrain, one and batched, and the admissible touchdown angles on it: also run before a
    terrain plan's clock starts (service/usecases/terrain_plans.py), so that a first plan on a fresh install does
    not spend its time budget compiling them (a new user's first `hopper plan --terrain` stopped at 2.26 s with 5
    nodes; the same command then planned in 0.44 s)."""
    from workers.footholds import Footholds
    from workers.model.descent import descend, descend_batch
    from workers.model.terrain import flat

    states, controls = np.tile([0.0, 3.0, 1.5], (4, 1)), np.full(4, 0.227)
    descend(flat(), (0.0, 3.0, 1.5), 0.227)
    descend_batch(flat(), states, controls)
    footholds = Footholds(flat(), 0.02, (-0.5, 1.0))
    footholds.intervals((0.0, 3.0, 1.5))
    footholds.intervals_batch(states)
    footholds.admissible((0.0, 3.0, 1.5), 0.227)


if __name__ == "__main__":
    compile_kernels()
