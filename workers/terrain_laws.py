"""The control laws that see the terrain, by name: online-foothold (workers/terrain_control.py) and nmpc
(workers/nmpc.py). An execution's controller of that name (service/planning/controllers.py) is one of them."""

from __future__ import annotations

from workers.model import HopperParams, OrbitalLyapunov
from workers.model.robot import PAPER, Robot
from workers.model.terrain import Terrain
from workers.nmpc import NmpcLaw
from workers.terrain_control import FootholdLaw, TerrainLaw

TERRAIN_LAWS: dict[str, type[TerrainLaw]] = {law.name: law for law in (FootholdLaw, NmpcLaw)}


def make_terrain_law(name: str, terrain: Terrain, policy=None, lyapunov: OrbitalLyapunov | None = None,
                     params: HopperParams | None = None, *, robot: Robot = PAPER, **options) -> TerrainLaw:
    """The terrain law of that name (TERRAIN_LAWS) on `terrain` for `robot` (options: margin; nmpc's budget_ms, seed)."""
    if name not in TERRAIN_LAWS:
        raise ValueError(f"terrain control law must be one of {', '.join(TERRAIN_LAWS)}, got {name!r}")
    return TERRAIN_LAWS[name](terrain, policy, lyapunov, params, robot=robot, **options)
