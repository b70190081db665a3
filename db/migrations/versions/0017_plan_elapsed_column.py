"""the plan log's planning time as a column, which a listing shows (no JSON read): `hopper plans list`'s elapsed ms

- plans.elapsed_ms: the plan's planning time (ms), its result's elapsed_ms; NULL when the result has none

Filled from each plan's result.

Revision ID: 0017
Revises: 0016
Create Date: 2026-12-18
"""

import json

import sqlalchemy as sa
from alembic import op

revision = "0017"
down_revision = "0016"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("plans", sa.Column("elapsed_ms", sa.Float, nullable=True))
    conn = op.get_bind()
    plans = sa.table("plans", sa.column("id", sa.Integer), sa.column("result", sa.JSON),
                     sa.column("elapsed_ms", sa.Float))
    for pid, result in conn.execute(sa.select(plans.c.id, plans.c.result)).all():
        r = json.loads(result) if isinstance(result, str) else (result or {})
        if r.get("elapsed_ms") is not None:
            conn.execute(plans.update().where(plans.c.id == pid).values(elapsed_ms=float(r["elapsed_ms"])))


def downgrade() -> None:
    # a plain DROP COLUMN on both (SQLite >= 3.35), as 0015's; it looks first (0014 says why)
    if "elapsed_ms" in {c["name"] for c in sa.inspect(op.get_bind()).get_columns("plans")}:
        op.execute("ALTER TABLE plans DROP COLUMN elapsed_ms")
