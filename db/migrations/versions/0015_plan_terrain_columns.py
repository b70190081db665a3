"""the plan log's terrain columns: a terrain plan's start X and goal_x, which a listing shows (no JSON read)

- plans.start_x: the X of a terrain plan's start [X, xdot, Y] (start_xdot and start_y hold the other two); NULL on
  flat ground
- plans.goal_x: the position beyond which its goal gait is reached (the request's goal_x); NULL when none

Filled from each terrain plan's request (plans.terrain_id set: a flat plan has neither).

Revision ID: 0015
Revises: 0014
Create Date: 2026-12-18
"""

import json

import sqlalchemy as sa
from alembic import op

revision = "0015"
down_revision = "0014"
branch_labels = None
depends_on = None

COLUMNS = ("start_x", "goal_x")


def upgrade() -> None:
    for name in COLUMNS:
        op.add_column("plans", sa.Column(name, sa.Float, nullable=True))
    conn = op.get_bind()
    plans = sa.table("plans", sa.column("id", sa.Integer), sa.column("request", sa.JSON),
                     sa.column("terrain_id", sa.Integer), *(sa.column(n, sa.Float) for n in COLUMNS))
    q = sa.select(plans.c.id, plans.c.request).where(plans.c.terrain_id.is_not(None))
    for pid, request in conn.execute(q).all():
        r = json.loads(request) if isinstance(request, str) else (request or {})
        start = r.get("start") or []
        conn.execute(plans.update().where(plans.c.id == pid).values(
            start_x=start[0] if len(start) == 3 else None, goal_x=r.get("goal_x")))


def downgrade() -> None:
    # a plain DROP COLUMN on both (SQLite >= 3.35), as 0014's; each step looks first (0014 says why)
    insp = sa.inspect(op.get_bind())
    have = {c["name"] for c in insp.get_columns("plans")}
    for name in reversed(COLUMNS):
        if name in have:
            op.execute(f"ALTER TABLE plans DROP COLUMN {name}")
