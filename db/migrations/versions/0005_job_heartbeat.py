"""jobs: who drives a running job and when it last said so (a heartbeat, apart from its progress)

- jobs.runner: the process that drives the job (host/pid)
- jobs.heartbeat_at: written every few seconds while it does; a job whose heartbeat stopped is taken over

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-15
"""

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("jobs", sa.Column("runner", sa.String(128), nullable=True))
    op.add_column("jobs", sa.Column("heartbeat_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    op.drop_column("jobs", "heartbeat_at")
    op.drop_column("jobs", "runner")
