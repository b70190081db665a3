"""executions: Monte Carlo rollouts of stored plans

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-14
"""

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "executions",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("plan_id", sa.Integer, sa.ForeignKey("plans.id", ondelete="CASCADE"), nullable=False),
        sa.Column("policy_id", sa.Integer, sa.ForeignKey("policies.id", ondelete="SET NULL")),
        sa.Column("controller", sa.String(16), nullable=False),
        sa.Column("n_trials", sa.Integer, nullable=False),
        sa.Column("success_rate", sa.Float, nullable=False),
        sa.Column("parameters", sa.JSON, nullable=False),
        sa.Column("summary", sa.JSON, nullable=False),
        sa.Column("trials", sa.JSON, nullable=False),
    )
    op.create_index("ix_executions_plan_id", "executions", ["plan_id"])


def downgrade() -> None:
    op.drop_index("ix_executions_plan_id", "executions")
    op.drop_table("executions")
