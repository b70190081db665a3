"""rate_counts and revoked_sessions, shared by every API worker process; plans.payload_bytes

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-17
"""

import sqlalchemy as sa
from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # One row per (bucket, client address, fixed window): every worker process increments the same row,
    # so a limit is counted once for the whole service, not once per process.
    op.create_table(
        "rate_counts",
        sa.Column("bucket", sa.String(32), primary_key=True),
        sa.Column("client", sa.String(64), primary_key=True),
        sa.Column("window_start", sa.BigInteger(), primary_key=True),  # Unix seconds
        sa.Column("expires_at", sa.BigInteger(), nullable=False),  # no longer read after this (Unix seconds)
        sa.Column("count", sa.Integer(), nullable=False),
    )
    op.create_index("ix_rate_counts_expires_at", "rate_counts", ["expires_at"])
    # Dashboard sessions logged out before their maximum age: refused until then, dropped after.
    op.create_table(
        "revoked_sessions",
        sa.Column("sid", sa.String(64), primary_key=True),
        sa.Column("expires_at", sa.BigInteger(), nullable=False),  # the session's own end (Unix seconds)
    )
    op.create_index("ix_revoked_sessions_expires_at", "revoked_sessions", ["expires_at"])
    # What a logged plan weighs (its request and result as stored): the anonymous log is bounded in bytes.
    op.add_column("plans", sa.Column("payload_bytes", sa.Integer(), nullable=False, server_default="0"))
    if op.get_bind().dialect.name == "postgresql":
        op.execute("UPDATE plans SET payload_bytes = octet_length(request::text) + octet_length(result::text)")
    else:
        op.execute("UPDATE plans SET payload_bytes = length(CAST(request AS BLOB)) + length(CAST(result AS BLOB))")


def downgrade() -> None:
    op.drop_column("plans", "payload_bytes")
    op.drop_index("ix_revoked_sessions_expires_at", table_name="revoked_sessions")
    op.drop_table("revoked_sessions")
    op.drop_index("ix_rate_counts_expires_at", table_name="rate_counts")
    op.drop_table("rate_counts")
