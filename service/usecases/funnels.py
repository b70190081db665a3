"""Verified funnels of a policy: c* per fixed point (workers/funnels.py), read and drawn."""

from __future__ import annotations

from typing import get_args

from pydantic import BaseModel, Field

from db.records import FunnelRecord
from service.usecases.context import Context
from service.usecases.errors import NotFound
from service.usecases.fields import OneStepLaw, view_of
from service.usecases.robots import require_robot, robot_by_id
from workers.control_laws import FUNNEL_LAWS

#: The control law a funnel was verified for (as POST /control's method and an execution's controller name it).
FunnelController = OneStepLaw
assert set(get_args(FunnelController)) == set(FUNNEL_LAWS)
CONTROLLER_DESCRIPTION = ("the control law the funnels were verified for, named as POST /control's method and an "
                          "execution's controller: policy or online")

FunnelView = view_of(FunnelRecord, "FunnelView", doc="The verified level c* of one fixed point's funnel.",
                     exclude=("failures",),
                     n_failures=(int, Field(description="sampled states that failed the condition")))


class FunnelsReport(BaseModel):
    policy_id: int
    controller: FunnelController = Field(description=CONTROLLER_DESCRIPTION)
    funnels: list[FunnelView]
    verified: int = Field(description="fixed points with c* > 0")
    message: str = Field("", description="what to run when none is stored")


def require_policy_id(ctx: Context, policy_id: int | None, robot: str | None = None) -> int:
    """The policy's id (None: the latest, of `robot` when named); NotFound when there is none."""
    if policy_id is None and robot is not None:
        policy_id = ctx.store.policies.latest_id(robot_id=require_robot(ctx, robot)[0])
        if policy_id is None:
            raise NotFound(f"no trained policy of the robot {robot!r}")
    policy = ctx.store.policies.get(policy_id, with_checkpoint=False)
    if policy is None:
        raise NotFound(f"no policy with id {policy_id}" if policy_id is not None else "no trained policy")
    return policy.id


def policy_funnels(ctx: Context, policy_id: int | None, controller: FunnelController = "policy", *,
                   robot: str | None = None) -> FunnelsReport:
    pid = require_policy_id(ctx, policy_id, robot)
    rows = ctx.store.funnels.list(pid, controller=controller)
    message = "" if rows else (f"no funnels verified for policy {pid} ({controller}): run `hopper validate --funnels "
                               f"--policy {pid}` or POST /jobs/funnels")
    return FunnelsReport(policy_id=pid, controller=controller, funnels=[FunnelView.model_validate(r) for r in rows],
                         verified=sum(r.c_star > 0 for r in rows), message=message)


def funnel_summary(ctx: Context, policy_id: int) -> dict | None:
    """{n, verified, median c*} of a policy's funnels (the policy's own controller), None when none is stored."""
    import statistics

    levels = [c for *_, c in ctx.store.funnels.levels(policy_id)]
    if not levels:
        return None
    return {"n": len(levels), "verified": sum(c > 0 for c in levels), "median": statistics.median(levels)}


def funnels_figure(ctx: Context, policy_id: int | None, controller: FunnelController = "policy") -> bytes:
    """Each ellipse with its verified level inside it and the failing samples marked (PNG)."""
    from service.figures.funnel_figure import funnel_figure_png

    pid = require_policy_id(ctx, policy_id)
    rows = ctx.store.funnels.list(pid, controller=controller)
    if not rows:
        raise NotFound(f"no funnels verified for policy {pid} ({controller})")
    n_ok = sum(r.c_star > 0 for r in rows)
    r0 = rows[0]
    title = (f"policy {pid}, {controller}: c* verified on {n_ok} of {len(rows)} fixed points "
             f"({r0.n} states each in V <= {r0.c:g}, {r0.method} path; >= {100 * r0.target:g} % with "
             f"{100 * r0.confidence:g} % confidence)")
    key = ("funnels", pid, controller, max(r.created_at for r in rows))
    robot = robot_by_id(ctx, r0.robot_id)  # its ellipse and box
    return ctx.drawn.get(key, lambda: funnel_figure_png(rows, title=title, robot=robot))
