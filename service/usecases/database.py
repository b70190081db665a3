"""The database itself: migrating a server, and checking that what is stored is consistent and true."""

from __future__ import annotations

import hashlib
from dataclasses import asdict

import numpy as np
from pydantic import BaseModel, Field

from db.records import JobKind
from service.settings import Settings
from service.usecases.context import Context, open_context

#: A fixed point's theta* reproduces its cycle when one passive step returns within this (m/s, m);
#: the fast path's one-step error is ~3e-8.
CYCLE_TOLERANCE = 1e-6
#: Relative slack on the decay condition when a feasible row is re-simulated with the same fast path.
DECAY_TOLERANCE = 1e-6
CHUNK = 50_000


def upgrade(settings: Settings) -> tuple[str, str]:
    """Migrate the database to the head revision; returns (its URL without password, the revision)."""
    ctx = open_context(settings, migrate=True)
    try:
        return ctx.store.safe_url, ctx.store.revision()
    finally:
        ctx.close()


class CheckItem(BaseModel):
    name: str
    ok: bool
    checked: int = Field(description="how many things were checked")
    failures: list[str] = Field(default_factory=list, description="the first few that failed")
    n_failed: int = 0
    note: str = ""


class CheckReport(BaseModel):
    url: str
    ok: bool
    items: list[CheckItem]
    robots: list[dict] = Field(default_factory=list, description="each robot's rows per table (db RobotCounts)")


def _item(name: str, checked: int, failures: list[str], note: str = "") -> CheckItem:
    return CheckItem(name=name, ok=not failures, checked=checked, failures=failures[:10], n_failed=len(failures),
                     note=note)


def robot_items(store) -> list[CheckItem]:
    """Everything computed belongs to one robot: a policy is trained on its own robot's jobs only (a table of two
    machines would fit neither; `trained_on` is a list of job ids, which no foreign key checks)."""
    bad = []
    policies = store.policies.list(limit=1_000_000)
    for p in policies:
        for j in p.trained_on or []:
            job = store.jobs.get(j)
            if job is not None and job.robot_id != p.robot_id:
                bad.append(f"policy {p.id} (robot id {p.robot_id}) was trained on job {j} of robot id {job.robot_id}")
    return [_item("every policy was trained on its own robot's jobs", len(policies), bad)]


def check_store(ctx: Context) -> CheckReport:
    """Every job's counters equal its rows; no orphan rows; every fixed point's theta* reproduces its
    cycle; every row stored as feasible re-simulates (fast path) with V_k+1 <= (1 - alpha) V_k; every
    policy's bytes match their sha256; rows of a robot point only at rows of that robot (each robot's
    rows per table in the report's `robots` and that item's note)."""
    from workers.jobspec import OptimiseJobSpec
    from workers.model import HopperParams, apex_map

    store = ctx.store
    items = []
    counts = [c for c in store.jobs.counts() if c.kind == JobKind.OPTIMISE]  # only they have rows
    active = [c for c in counts if c.status.active]
    bad = [f"job {c.job_id}: n_done {c.n_done} / n_infeasible {c.n_infeasible}, rows {c.rows} / infeasible {c.infeasible_rows}"
           for c in counts if c.status.finished and (c.n_done, c.n_infeasible) != (c.rows, c.infeasible_rows)]
    items.append(_item("optimisation jobs' counts equal their rows", len(counts) - len(active), bad,
                       f"{len(active)} queued or running jobs not checked" if active else ""))
    orphans = store.samples.orphans()
    items.append(_item("no orphan rows", store.samples.count(), [f"{orphans} samples without a job or fixed point"]
                       if orphans else []))
    fps = store.fixed_points.list()
    bad = []
    for fp in fps:
        params = HopperParams(**fp.params)
        b = apex_map([fp.xdot, fp.y], [fp.theta_star, 0.0, 0.0], params)
        err = float(np.abs(b.next_states[0] - (fp.xdot, fp.y)).max()) if b.ok[0] else float("inf")
        if not err <= CYCLE_TOLERANCE:
            bad.append(f"fixed point {fp.id} ({fp.xdot:g}, {fp.y:g}): one step with theta* = {fp.theta_star:.12g} "
                       f"misses it by {err:.1e}")
    items.append(_item("every fixed point's theta* reproduces its cycle", len(fps), bad))
    bad, n = [], 0
    for job in store.jobs.list(kind=JobKind.OPTIMISE, limit=1_000_000):
        spec = OptimiseJobSpec.from_dict(job.parameters)
        s = spec.optimise_settings
        rows = list(store.samples.export(job_id=job.id, feasible=True))
        for i in range(0, len(rows), CHUNK):
            part = rows[i:i + CHUNK]
            x = np.array([[r.xdot, r.y] for r in part])
            u = np.array([[r.theta, r.p_c, r.p_r] for r in part])
            xi = np.array([[r.fixed_xdot, r.fixed_y] for r in part])
            b = apex_map(x, u, s.params)
            v_next = np.where(b.ok, s.lyapunov.value(b.next_states, xi), np.inf)
            v_k = np.array([r.v_k for r in part])
            # a fixed point's own row (V_k = 0) meets its bound 0 only up to the cycle's round-off: V of a miss of
            # CYCLE_TOLERANCE on both axes is the absolute slack (issue 31's trial: V_k+1 = 1.15e-15 > 0 failed)
            atol = (CYCLE_TOLERANCE / s.lyapunov.s1) ** 2 + (CYCLE_TOLERANCE / s.lyapunov.s2) ** 2
            holds = s.lyapunov.decay_holds(v_next, v_k, rtol=DECAY_TOLERANCE, atol=atol)
            bound = s.lyapunov.decay_bound(v_k)
            n += len(part)
            for j in np.flatnonzero(~holds):
                r = part[j]
                bad.append(f"job {job.id}, fixed point ({r.fixed_xdot:g}, {r.fixed_y:g}), ic {r.ic_index}: "
                           f"V_k+1 = {v_next[j]:.3g} > (1 - alpha) V_k = {bound[j]:.3g}")
    items.append(_item("every feasible row re-simulates within its decay bound", n, bad))
    bad, n = [], 0
    for pid, digest, blob in store.policies.checkpoints():
        n += 1
        if hashlib.sha256(blob).hexdigest() != digest:
            bad.append(f"policy {pid}: its bytes do not match its sha256 {digest[:16]}...")
    items.append(_item("every policy's bytes match their sha256", n, bad))
    per_robot = [asdict(c) for c in store.robots.counts()]
    rows = sum(c[t] for c in per_robot for t in ("jobs", "samples", "fixed_points", "policies", "plans", "executions",
                                                   "funnels", "benchmarks"))
    items.append(_item("rows of a robot point only at rows of that robot", rows, store.robots.mixed(),
                       "; ".join(f"{c['name']}: {c['jobs']} jobs, {c['samples']} samples, {c['fixed_points']} fixed "
                                 f"points, {c['policies']} policies, {c['plans']} plans, {c['executions']} executions, "
                                 f"{c['funnels']} funnels, {c['benchmarks']} benchmarks" for c in per_robot)))
    items.extend(robot_items(store))
    return CheckReport(url=store.safe_url, ok=all(i.ok for i in items), items=items, robots=per_robot)
