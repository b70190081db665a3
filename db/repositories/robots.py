"""The robots table: hoppers as data. A robot that stored rows use is never changed or deleted (their
numbers were computed for it): a new robot is added instead."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import delete, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import aliased

from db.errors import AlreadyExists, InUse
from db.models import Benchmark, Execution, FixedPoint, Funnel, Job, Plan, Policy, Robot, Sample
from db.records import RobotRecord, robot_columns
from db.transaction import Repository, valid_id

#: The tables whose rows belong to a robot, by the name usage() counts them under.
OWNED = {"jobs": Job, "fixed_points": FixedPoint, "policies": Policy, "plans": Plan, "executions": Execution,
         "benchmarks": Benchmark, "funnels": Funnel}


@dataclass(frozen=True)
class RobotCounts:
    """One robot's rows per table (samples through their jobs): what `hopper db check` reports per robot."""

    robot_id: int
    name: str
    jobs: int
    samples: int
    fixed_points: int
    policies: int
    plans: int
    executions: int
    funnels: int
    benchmarks: int


def _usage_in(s, robot_id: int) -> dict[str, int]:
    """Rows per table that belong to the robot, the tables without any left out."""
    counts = {t: int(s.scalar(select(func.count()).select_from(m).where(m.robot_id == robot_id)))
              for t, m in OWNED.items()}
    return {t: n for t, n in counts.items() if n}


def _name_taken(exc: IntegrityError) -> bool:
    """The unique name refused the row (Postgres names the constraint, SQLite the column)."""
    text = str(exc.orig)
    return "uq_robots_name" in text or "robots.name" in text


class RobotRepository(Repository):
    def add(self, spec: dict) -> RobotRecord:
        """Store a robot (spec in Robot.as_dict's form), in one transaction; AlreadyExists when its name is
        taken. The unique constraint decides, so of two processes adding one name only one succeeds."""
        values = robot_columns(spec)

        def fn(s):
            robot = Robot(**values)
            s.add(robot)
            s.flush()
            return RobotRecord.from_orm(robot)

        try:
            return self.tx.run(fn, retry=False)  # an insert is not idempotent
        except IntegrityError as exc:
            if _name_taken(exc):
                raise AlreadyExists("robot", values["name"]) from exc
            raise

    def get(self, name: str) -> RobotRecord | None:
        q = select(Robot).where(Robot.name == name)
        return self.tx.run(lambda s: (lambda r: RobotRecord.from_orm(r) if r else None)(s.scalars(q).first()))

    def get_id(self, robot_id: int) -> RobotRecord | None:
        return self._by_id(Robot, robot_id, RobotRecord.from_orm)

    def list(self) -> list[RobotRecord]:
        """Every robot, in the order they were added (the paper's first)."""
        return self.tx.run(lambda s: [RobotRecord.from_orm(r) for r in s.scalars(select(Robot).order_by(Robot.id))])

    def usage(self, robot_id: int) -> dict[str, int]:
        """Rows per table that belong to the robot ({} when none do)."""
        if not valid_id(robot_id):
            return {}
        return self.tx.run(lambda s: _usage_in(s, robot_id))

    def _locked(self, s, name: str):
        """The robot's row, locked on Postgres (a row that points at it waits for the lock: the usage
        counted under it stays true until the commit); SQLite writes one transaction at a time."""
        q = select(Robot).where(Robot.name == name)
        if self.tx.dialect == "postgresql":
            q = q.with_for_update()
        return s.scalars(q).first()

    def delete(self, name: str) -> bool:
        """Delete an unused robot; False when there is none of that name, InUse when rows use it."""
        def fn(s):
            robot = self._locked(s, name)
            if robot is None:
                return False
            usage = _usage_in(s, robot.id)
            if usage:
                raise InUse(usage, name)
            s.execute(delete(Robot).where(Robot.id == robot.id))
            return True

        return self.tx.run(fn, retry=False)

    def replace(self, name: str, spec: dict) -> RobotRecord | None:
        """Change an unused robot's numbers (its id kept; spec's name may rename it); None when there is
        none of that name, InUse when rows use it, AlreadyExists when the new name is another robot's."""
        values = robot_columns(spec)

        def fn(s):
            robot = self._locked(s, name)
            if robot is None:
                return None
            usage = _usage_in(s, robot.id)
            if usage:
                raise InUse(usage, name)
            if values["name"] != name and s.scalar(select(Robot.id).where(Robot.name == values["name"])) is not None:
                raise AlreadyExists("robot", values["name"])
            s.execute(update(Robot).where(Robot.id == robot.id).values(**values))
            s.expire(robot)
            return RobotRecord.from_orm(s.get(Robot, robot.id))

        try:
            return self.tx.run(fn, retry=False)
        except IntegrityError as exc:
            if _name_taken(exc):  # taken meanwhile, by another process
                raise AlreadyExists("robot", values["name"]) from exc
            raise

    def counts(self) -> list[RobotCounts]:
        """Every robot's rows per table, samples counted through their jobs."""
        def fn(s):
            per = {t: dict(s.execute(select(m.robot_id, func.count()).group_by(m.robot_id)).all())
                   for t, m in OWNED.items()}
            samples = dict(s.execute(select(Job.robot_id, func.count(Sample.id)).join(Job, Job.id == Sample.job_id)
                                     .group_by(Job.robot_id)).all())
            return [RobotCounts(robot_id=rid, name=name, samples=int(samples.get(rid, 0)),
                                **{t: int(per[t].get(rid, 0)) for t in OWNED})
                    for rid, name in s.execute(select(Robot.id, Robot.name).order_by(Robot.id))]

        return self.tx.run(fn)

    def mixed(self, limit: int = 10) -> list[str]:
        """Rows that point at a row of another robot (an execution and its plan, a funnel and its policy,
        a sample's fixed point and its job, ...): none in a true store. The first `limit` of each kind."""
        def fn(s):
            found = []
            for child, column, parent, what, of in _LINKS:
                p = aliased(parent)
                q = (select(child.id, child.robot_id, p.id, p.robot_id).join(p, p.id == getattr(child, column))
                     .where(child.robot_id != p.robot_id).order_by(child.id).limit(limit))
                found += [f"{what} {c} (robot {rc}) {of} {pid} (robot {rp})" for c, rc, pid, rp in s.execute(q)]
            q = (select(Job.id, Job.robot_id, FixedPoint.robot_id, func.count(Sample.id))
                 .join(Job, Job.id == Sample.job_id).join(FixedPoint, FixedPoint.id == Sample.fixed_point_id)
                 .where(Job.robot_id != FixedPoint.robot_id).group_by(Job.id, Job.robot_id, FixedPoint.robot_id)
                 .order_by(Job.id).limit(limit))
            found += [f"job {j} (robot {rj}): {n} samples of fixed points of robot {rf}" for j, rj, rf, n in s.execute(q)]
            return found

        return self.tx.run(fn)


#: Links between rows of robot-owned tables: (child, its column, parent, the child's noun, the link's words).
_LINKS = [(Plan, "policy_id", Policy, "plan", "uses policy"),
          (Execution, "plan_id", Plan, "execution", "of plan"),
          (Execution, "policy_id", Policy, "execution", "uses policy"),
          (Execution, "job_id", Job, "execution", "stored by job"),
          (Funnel, "policy_id", Policy, "funnel", "of policy"),
          (Funnel, "job_id", Job, "funnel", "stored by job"),
          (Benchmark, "policy_id", Policy, "benchmark", "uses policy"),
          (Policy, "train_job_id", Job, "policy", "trained by job")]
