"""funnels: verified regions of attraction, c* per (policy, controller, fixed point)

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-15
"""

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "funnels",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("policy_id", sa.Integer(), sa.ForeignKey("policies.id", ondelete="CASCADE"), nullable=False),
        sa.Column("job_id", sa.Integer(), sa.ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True),
        sa.Column("controller", sa.String(16), nullable=False),
        sa.Column("fixed_xdot", sa.Float(), nullable=False),
        sa.Column("fixed_y", sa.Float(), nullable=False),
        sa.Column("c", sa.Float(), nullable=False),
        sa.Column("c_star", sa.Float(), nullable=False),
        sa.Column("n", sa.Integer(), nullable=False),
        sa.Column("n_within", sa.Integer(), nullable=False),
        sa.Column("n_met_within", sa.Integer(), nullable=False),
        sa.Column("lower_bound", sa.Float(), nullable=False),
        sa.Column("share_met", sa.Float(), nullable=False),
        sa.Column("share_strict", sa.Float(), nullable=False),
        sa.Column("v_floor", sa.Float(), nullable=False),
        sa.Column("seed", sa.Integer(), nullable=False),
        sa.Column("alpha", sa.Float(), nullable=False),
        sa.Column("confidence", sa.Float(), nullable=False),
        sa.Column("target", sa.Float(), nullable=False),
        sa.Column("method", sa.String(16), nullable=False),
        sa.Column("failures", sa.JSON(), nullable=False),
        sa.UniqueConstraint("policy_id", "controller", "fixed_xdot", "fixed_y", name="uq_funnels_point"),
    )
    op.create_index("ix_funnels_policy_id", "funnels", ["policy_id"])


def downgrade() -> None:
    op.drop_index("ix_funnels_policy_id", table_name="funnels")
    op.drop_table("funnels")
