"""What a chunk's solved initial conditions tell the next solve: the order that puts each one after its nearest
neighbour, and a start predicted from the neighbours' solutions (workers/trajopt/solver.py's "neighbour" solver)."""

from __future__ import annotations

import numpy as np

#: Solved neighbours of the nearest one that fit the local slope of the solutions.
SLOPE_NEIGHBOURS = 4
#: An optimum this far (scaled units, any component) from its predicted start is checked against the optimum from
#: the neighbour's own solution (measured on the whole box: a jump to another, dearer basin).
JUMP = 1.0


def predicted_start(sx: np.ndarray, sz: np.ndarray, a: int, x: np.ndarray, scale: np.ndarray, settings, u_scale):
    """The nearest solved neighbour's solution moved to x along the solution's slope (dz/dx, least squares over
    the nearest one's own solved neighbours): on a ring or a ray of the grid, where the optimum moves smoothly, it
    starts SLSQP nearer the optimum than the neighbour's own solution."""
    dx = (sx - sx[a]) / scale
    dd = np.sum(dx ** 2, axis=1)
    dd[a] = np.inf
    near = np.argsort(np.round(dd, 9), kind="stable")[:SLOPE_NEIGHBOURS]  # ties by index, as in neighbour_order
    near = near[np.isfinite(dd[near]) & (dd[near] > 0)]
    if len(near) < 2:
        return sz[a]
    A, dz = dx[near], sz[near] - sz[a]
    n = A.T @ A  # the normal equations, 2 x 2 (lstsq costs ten times more)
    det = n[0, 0] * n[1, 1] - n[0, 1] * n[1, 0]
    if abs(det) > 1e-9 * (n[0, 0] + n[1, 1]) ** 2:
        J = np.array([[n[1, 1], -n[0, 1]], [-n[1, 0], n[0, 0]]]) @ (A.T @ dz) / det
    else:  # the neighbours on one line: the least-norm slope
        J, *_ = np.linalg.lstsq(A, dz, rcond=None)
    z = sz[a] + ((x - sx[a]) / scale) @ J
    lo, hi = settings.bounds.lo / u_scale, settings.bounds.hi / u_scale
    return np.clip(z, lo, hi)


def neighbour_order(states: np.ndarray, x_i, scale: np.ndarray) -> list[int]:
    """An order of the chunk's initial conditions in which each one comes right after its nearest neighbour among
    those before it (Prim's order on distances in the ellipse's units, from the one nearest the fixed point): a
    grid's next level on the same angle or next angle on the same level, a random sample's nearest point."""
    x = np.asarray(states, dtype=float) / scale
    n = len(x)
    if n == 0:
        return []
    # distances rounded: a grid's ties (equal steps) are broken by index, not by the rounding of the robot's units,
    # so that a dynamically similar robot's table is solved in the same order
    def tie(d):
        return np.round(d, 9)

    first = int(np.argmin(tie(np.sum((x - np.asarray(x_i, dtype=float) / scale) ** 2, axis=1))))
    order, done = [first], np.zeros(n, dtype=bool)
    done[first] = True
    dist = np.sum((x - x[first]) ** 2, axis=1)
    for _ in range(n - 1):
        j = int(np.argmin(np.where(done, np.inf, tie(dist))))
        order.append(j)
        done[j] = True
        dist = np.minimum(dist, np.sum((x - x[j]) ** 2, axis=1))
    return order
