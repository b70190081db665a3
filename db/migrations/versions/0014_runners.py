"""runners and stored limit cycles' method (issue 33: a job's fixed cost)

- table runners: one row per live job runner (`hopper runner`, the API's), its name and when it last said it
  is alive (heartbeat_at, every poll); `hopper optimise` hands its job to one whose beat is fresh instead of
  starting a Ray cluster of its own. A runner deletes its row when it stops; a killed one's row goes stale.
- fixed_points.cycle_version: how the row's theta* was computed (workers/model/limit_cycle.py's
  LIMIT_CYCLE_VERSION); a job reads a stored cycle instead of recomputing it only when it is the current
  method's. Rows stored before this migration have NULL: recomputed (and stamped) by the next job that needs them.

Revision ID: 0014
Revises: 0013
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0014"
down_revision = "0013"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "runners",
        sa.Column("name", sa.String(200), primary_key=True),  # JobRunner.name: "runner host/pid"
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("heartbeat_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.add_column("fixed_points", sa.Column("cycle_version", sa.String(40), nullable=True))


def downgrade() -> None:
    # A plain DROP COLUMN on both (SQLite >= 3.35): no rebuild of fixed_points, which optimisation_table reads.
    # SQLite does not roll it back when a revision below refuses its downgrade (0012's check): the next attempt
    # finds it gone, so each step looks first.
    insp = sa.inspect(op.get_bind())
    if "cycle_version" in {c["name"] for c in insp.get_columns("fixed_points")}:
        op.execute("ALTER TABLE fixed_points DROP COLUMN cycle_version")
    op.execute("DROP TABLE IF EXISTS runners")
