"""The plans table: every plan request and the answer the service gave."""

from __future__ import annotations

from sqlalchemy import delete, func, insert, select

from db import PAPER_ROBOT_ID
from db.models import Execution, Plan, utcnow
from db.session import dumps_json
from db.records import PlanRecord
from db.terrain_spec import on_terrain
from db.transaction import Repository


_INSERT = insert(Plan.__table__).returning(Plan.__table__.c.id)


def prune_every(keep: int) -> int:
    """How many plans are logged between two prunings of a log that keeps `keep`."""
    return max(1, min(100, keep // 100))


def payload_bytes(request: dict, result: dict) -> int:
    """What a plan weighs in the log: its request and result as the JSON columns store them (UTF-8)."""
    return len(dumps_json(request).encode()) + len(dumps_json(result).encode())


class PlanRepository(Repository):
    def add(self, *, request: dict, result: dict, policy_id: int | None, anonymous: bool = False,
            keep_anonymous: int | None = None, keep_anonymous_bytes: int | None = None,
            robot_id: int = PAPER_ROBOT_ID, terrain_id: int | None = None) -> int:
        """Log a plan. An anonymous one (made without the token) also prunes the anonymous log to its
        newest keep_anonymous plans and to its newest plans that weigh keep_anonymous_bytes in all, in
        the same transaction; a plan that was executed is kept (and not weighed).

        The pruning walks the anonymous log, so it runs on one insert in keep_anonymous/100 (at most
        100): the log holds at most 1 % more than it keeps, and at most that many plans beyond its bytes
        (100 stored trees of 0.37 MB: 37 MB). (One compiled INSERT ... RETURNING
        with the values bound: the ORM's unit of work, or a statement built with its values, whose cache
        key SQLAlchemy computes over the JSON, cost more than the insert: 0.64 ms in all before.)"""
        # the listing's (xdot, y): a terrain plan's start is (X, xdot, Y), its last two numbers; its X a column too
        given = request.get("start") or (None, None)
        start, goal = given[-2:], request.get("goal") or (None, None)
        values = dict(request=request, result=result, policy_id=policy_id, found=bool(result.get("found")),
                      status=str(result.get("status")), n_steps=int(result.get("n_steps", 0)), start_xdot=start[0],
                      start_y=start[1], goal_xdot=goal[0], goal_y=goal[1], planner=request.get("planner"),
                      anonymous=anonymous, created_at=utcnow(), payload_bytes=payload_bytes(request, result),
                      robot_id=robot_id, terrain_id=terrain_id, start_x=given[0] if len(given) == 3 else None,
                      goal_x=request.get("goal_x"), elapsed_ms=result.get("elapsed_ms"))
        every = prune_every(keep_anonymous if keep_anonymous is not None else 10_000)

        def fn(s):
            pid = int(s.connection().execute(_INSERT, values).scalar_one())
            if anonymous and pid % every == 0:
                if keep_anonymous is not None:
                    self._prune(s, keep_anonymous)
                if keep_anonymous_bytes is not None:
                    self._prune_bytes(s, keep_anonymous_bytes)
            return pid

        return self.tx.run(fn, retry=False)

    @staticmethod
    def _prune(s, keep: int) -> None:
        # the id of the newest anonymous plan beyond the `keep` newest (the index on (anonymous, id) walks it)
        cutoff = s.scalar(select(Plan.id).where(Plan.anonymous.is_(True)).order_by(Plan.id.desc())
                          .offset(keep).limit(1))
        if cutoff is not None:
            s.execute(delete(Plan).where(Plan.anonymous.is_(True), Plan.id <= cutoff,
                                         Plan.id.not_in(select(Execution.plan_id))))

    @staticmethod
    def _prune_bytes(s, budget: int) -> None:
        # the newest prunable plan (anonymous, never executed) beyond the newest that weigh `budget` in all:
        # a running sum of payload_bytes from the newest down
        prunable = (select(Plan.id, func.sum(Plan.payload_bytes).over(order_by=Plan.id.desc()).label("held"))
                    .where(Plan.anonymous.is_(True), Plan.id.not_in(select(Execution.plan_id))).subquery())
        cutoff = s.scalar(select(func.max(prunable.c.id)).where(prunable.c.held > budget))
        if cutoff is not None:
            s.execute(delete(Plan).where(Plan.anonymous.is_(True), Plan.id <= cutoff,
                                         Plan.id.not_in(select(Execution.plan_id))))

    def anonymous_bytes(self) -> int:
        """What the anonymous plans that may be pruned (never executed) weigh in all."""
        q = select(func.coalesce(func.sum(Plan.payload_bytes), 0)).where(Plan.anonymous.is_(True),
                                                                          Plan.id.not_in(select(Execution.plan_id)))
        return self.tx.run(lambda s: int(s.scalar(q)))

    def get(self, plan_id: int) -> PlanRecord | None:
        return self._by_id(Plan, plan_id, PlanRecord.from_orm)

    @staticmethod
    def _where(q, *, found: bool | None, robot_id: int | None, terrain_id: int | None):
        """The list's and the count's filters, one definition."""
        if robot_id is not None:
            q = q.where(Plan.robot_id == robot_id)
        if found is not None:
            q = q.where(Plan.found.is_(bool(found)))
        if terrain_id is not None:
            q = q.where(on_terrain(Plan, terrain_id))
        return q

    def list(self, *, limit: int = 100, offset: int = 0, found: bool | None = None,
             robot_id: int | None = None, terrain_id: int | None = None) -> list[PlanRecord]:
        q = self._where(select(Plan).order_by(Plan.id.desc()).limit(limit).offset(offset), found=found,
                        robot_id=robot_id, terrain_id=terrain_id)
        return self.tx.run(lambda s: [PlanRecord.from_orm(p, with_payload=False) for p in s.scalars(q)])

    def by_status(self, *, robot_id: int | None = None) -> dict[str, int]:
        """Logged plans counted by outcome (found, no_path, time_budget_exceeded, ...)."""
        q = select(Plan.status, func.count(Plan.id)).group_by(Plan.status).order_by(func.count(Plan.id).desc())
        if robot_id is not None:
            q = q.where(Plan.robot_id == robot_id)
        return self.tx.run(lambda s: {st: int(n) for st, n in s.execute(q)})

    def count(self, *, found: bool | None = None, robot_id: int | None = None, terrain_id: int | None = None) -> int:
        q = self._where(select(func.count(Plan.id)), found=found, robot_id=robot_id, terrain_id=terrain_id)
        return self.tx.run(lambda s: int(s.scalar(q)))
