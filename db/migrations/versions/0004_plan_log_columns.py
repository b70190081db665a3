"""the plan log: what a listing shows as columns (no JSON read), and which plans were anonymous

- plans.start_xdot, start_y, goal_xdot, goal_y, planner: filled from each row's request
- plans.anonymous: made without the token (kept up to HOPPER_PLAN_LOG_MAX); existing rows count as anonymous
- an index on (anonymous, id), which the pruning of the oldest anonymous plans walks

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-15
"""

import json

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None

COLUMNS = [("start_xdot", sa.Float), ("start_y", sa.Float), ("goal_xdot", sa.Float), ("goal_y", sa.Float),
           ("planner", sa.String(32))]


def upgrade() -> None:
    for name, kind in COLUMNS:
        op.add_column("plans", sa.Column(name, kind, nullable=True))
    op.add_column("plans", sa.Column("anonymous", sa.Boolean, nullable=False, server_default=sa.true()))
    op.create_index("ix_plans_anonymous_id", "plans", ["anonymous", "id"])
    conn = op.get_bind()
    plans = sa.table("plans", sa.column("id", sa.Integer), sa.column("request", sa.JSON),
                     *(sa.column(n, k) for n, k in COLUMNS))
    for pid, request in conn.execute(sa.select(plans.c.id, plans.c.request)).all():
        r = json.loads(request) if isinstance(request, str) else (request or {})
        start, goal = r.get("start") or [None, None], r.get("goal") or [None, None]
        conn.execute(plans.update().where(plans.c.id == pid).values(
            start_xdot=start[0], start_y=start[1], goal_xdot=goal[0], goal_y=goal[1], planner=r.get("planner")))


def downgrade() -> None:
    op.drop_index("ix_plans_anonymous_id", "plans")
    op.drop_column("plans", "anonymous")
    for name, _ in reversed(COLUMNS):
        op.drop_column("plans", name)
