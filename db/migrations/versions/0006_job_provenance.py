"""jobs: where and with what a job was submitted (code version, commit, host, Python, platform)

- jobs.provenance: JSON written once at submission; the runner column says where it ran

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-15
"""

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("jobs", sa.Column("provenance", sa.JSON(), nullable=True))


def downgrade() -> None:
    op.drop_column("jobs", "provenance")
