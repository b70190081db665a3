"""client_holds: the requests a client address holds at once, counted for every API worker process

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0011"
down_revision = "0010"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # One row per place a client address holds (its slot below HOPPER_MAX_PER_CLIENT): every worker process
    # takes places of the same rows, so the cap holds for the whole service, not once per process.
    op.create_table(
        "client_holds",
        sa.Column("client", sa.String(64), primary_key=True),
        sa.Column("slot", sa.Integer(), primary_key=True),
        sa.Column("holder", sa.String(64), nullable=False),  # the worker process that holds it
        sa.Column("expires_at", sa.Float(), nullable=False),  # free after this unless renewed (Unix seconds)
    )
    op.create_index("ix_client_holds_holder", "client_holds", ["holder"])
    op.create_index("ix_client_holds_expires_at", "client_holds", ["expires_at"])


def downgrade() -> None:
    op.drop_index("ix_client_holds_expires_at", table_name="client_holds")
    op.drop_index("ix_client_holds_holder", table_name="client_holds")
    op.drop_table("client_holds")
