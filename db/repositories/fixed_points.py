"""The fixed_points table: limit cycles, shared between jobs of the same model parameters."""

from __future__ import annotations

import hashlib
import json

from sqlalchemy import func, select

from db import PAPER_ROBOT_ID
from db.models import FixedPoint, Sample, utcnow
from db.records import FixedPointRecord
from db.transaction import Repository

#: Coordinates and levels given in a filter match stored ones this close (a typed 1.8571428571 finds 13/7).
COORDINATE_TOLERANCE = 1e-9


def params_key(params: dict) -> str:
    """Canonical text of the model parameters: fixed points are shared between jobs with equal keys."""
    canonical = json.dumps({k: float(v) for k, v in sorted(params.items())}, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


class FixedPointRepository(Repository):
    def upsert(self, *, xdot: float, y: float, theta_star: float, cycle_mcot: float, params: dict,
               robot_id: int = PAPER_ROBOT_ID, cycle_version: str | None = None) -> int:
        """The robot's limit cycle at (xdot, y) for these model parameters: inserted, or updated in place.
        cycle_version: the method that found it (stored cycles of the current method are read, not recomputed)."""
        key = params_key(params)
        stmt = self.tx.insert(FixedPoint).values(xdot=xdot, y=y, theta_star=theta_star, cycle_mcot=cycle_mcot,
                                                 params_key=key, params=params, created_at=utcnow(),
                                                 robot_id=robot_id, cycle_version=cycle_version)
        stmt = stmt.on_conflict_do_update(index_elements=["robot_id", "xdot", "y", "params_key"],
                                          set_={"theta_star": theta_star, "cycle_mcot": cycle_mcot,
                                                "cycle_version": cycle_version})

        def fn(s):
            s.execute(stmt)
            return s.scalar(select(FixedPoint.id).where(FixedPoint.robot_id == robot_id, FixedPoint.xdot == xdot,
                                                        FixedPoint.y == y, FixedPoint.params_key == key))

        return self.tx.run(fn)

    def stored_cycles(self, fixed_points, *, params: dict, robot_id: int, cycle_version: str
                      ) -> dict[tuple[float, float], FixedPointRecord]:
        """The robot's stored cycles at exactly these apex states, for these model parameters, found by the method
        `cycle_version` (a row of another robot, other parameters, another method or none recorded is not one)."""
        wanted = {(float(a), float(b)) for a, b in fixed_points}
        q = select(FixedPoint).where(FixedPoint.robot_id == robot_id, FixedPoint.params_key == params_key(params),
                                     FixedPoint.cycle_version == cycle_version)
        return self.tx.run(lambda s: {(f.xdot, f.y): FixedPointRecord.from_orm(f) for f in s.scalars(q)
                                      if (f.xdot, f.y) in wanted})

    def list(self, *, job_id: int | None = None, xdot: float | None = None, y: float | None = None,
             limit: int | None = None, offset: int = 0, robot_id: int | None = None) -> list[FixedPointRecord]:
        q = select(FixedPoint).order_by(FixedPoint.xdot, FixedPoint.y, FixedPoint.id).offset(offset)
        if limit is not None:
            q = q.limit(limit)
        if robot_id is not None:
            q = q.where(FixedPoint.robot_id == robot_id)
        if job_id is not None:
            q = q.where(FixedPoint.id.in_(select(Sample.fixed_point_id).where(Sample.job_id == job_id)))
        if xdot is not None:
            q = q.where(func.abs(FixedPoint.xdot - xdot) <= COORDINATE_TOLERANCE)
        if y is not None:
            q = q.where(func.abs(FixedPoint.y - y) <= COORDINATE_TOLERANCE)
        return self.tx.run(lambda s: [FixedPointRecord.from_orm(f) for f in s.scalars(q)])

    def get(self, fixed_point_id: int) -> FixedPointRecord | None:
        return self._by_id(FixedPoint, fixed_point_id, FixedPointRecord.from_orm)

    def count(self, *, robot_id: int | None = None) -> int:
        q = select(func.count(FixedPoint.id))
        if robot_id is not None:
            q = q.where(FixedPoint.robot_id == robot_id)
        return self.tx.run(lambda s: int(s.scalar(q)))
