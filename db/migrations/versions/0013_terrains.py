"""terrains: the ground a plan and an execution ran on (issue 32)

- table terrains: ground segments [[x_start, x_end, height], ...] (JSON, validated by
  workers/model/terrain.Terrain before they are stored), a name (unique, NULL for a terrain sent inline),
  the generator's kind and options when generated (terrain_courses.generate), a description, the number of
  segments, and `key`, the SHA-256 of the segments' canonical JSON (db/terrain_key.py: an inline terrain sent
  twice is stored once). The migration holds the terrain `flat` (id 1: one segment at height 0 over
  +-1e6 m, as workers/model/terrain.flat() has it); the other presets are stored by name on first use.
- terrain_id (nullable, FK terrains.id, indexed) on plans and executions: NULL is flat ground as before
  terrains (every row already stored).

SQLite adds the REFERENCES columns without a rebuild (ALTER TABLE ADD COLUMN, nullable), as 0012 does.

Revision ID: 0013
Revises: 0012
Create Date: 2026-12-17
"""

import hashlib
import json
from datetime import datetime, timezone

import sqlalchemy as sa
from alembic import op

revision = "0013"
down_revision = "0012"
branch_labels = None
depends_on = None

TABLES = ("plans", "executions")
#: workers/model/terrain.flat(), written out (a migration imports nothing that can change after it).
FLAT_SEGMENTS = [[-1.0e6, 1.0e6, 0.0]]


def _key(segments) -> str:
    # db/terrain_key.segments_key's rule, written out: canonical JSON of the floats, SHA-256
    text = json.dumps([[float(a), float(b), float(h)] for a, b, h in segments], separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def upgrade() -> None:
    conn = op.get_bind()
    terrains = op.create_table(
        "terrains",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("name", sa.String(60), nullable=True),
        sa.Column("key", sa.String(64), nullable=False),
        sa.Column("n_segments", sa.Integer(), nullable=False),
        sa.Column("segments", sa.JSON(), nullable=False),
        sa.Column("kind", sa.String(16), nullable=True),
        sa.Column("options", sa.JSON(), nullable=True),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.UniqueConstraint("name", name="uq_terrains_name"),
    )
    op.create_index("ix_terrains_key", "terrains", ["key"])
    op.bulk_insert(terrains, [dict(id=1, name="flat", key=_key(FLAT_SEGMENTS), n_segments=1, segments=FLAT_SEGMENTS,
                                   kind=None, options=None, description="flat ground at height 0",
                                   created_at=datetime.now(timezone.utc))])
    if conn.dialect.name == "postgresql":  # id 1 was given: the sequence must not hand it out again
        op.execute("SELECT setval(pg_get_serial_sequence('terrains', 'id'), (SELECT max(id) FROM terrains))")
    for table in TABLES:
        if conn.dialect.name == "sqlite":
            op.execute(f"ALTER TABLE {table} ADD COLUMN terrain_id INTEGER "
                       f"CONSTRAINT fk_{table}_terrain_id REFERENCES terrains (id)")
        else:
            op.add_column(table, sa.Column("terrain_id", sa.Integer(), nullable=True))
            op.create_foreign_key(f"fk_{table}_terrain_id", table, "terrains", ["terrain_id"], ["id"])
        op.create_index(f"ix_{table}_terrain_id", table, ["terrain_id"])


def downgrade() -> None:
    conn = op.get_bind()
    for table in TABLES:
        if conn.dialect.name == "sqlite":
            # a downgrade that a revision below refused (0012's check) rolls back after this one's table rebuilds:
            # SQLite keeps the rebuild's temporary table (created before its transaction began), which the next
            # attempt would collide with
            op.execute(f"DROP TABLE IF EXISTS _alembic_tmp_{table}")
        with op.batch_alter_table(table) as batch:
            batch.drop_index(f"ix_{table}_terrain_id")
            if conn.dialect.name != "sqlite":  # (SQLite reflects no name of an inline one)
                batch.drop_constraint(f"fk_{table}_terrain_id", type_="foreignkey")
            batch.drop_column("terrain_id")
    op.drop_index("ix_terrains_key", "terrains")
    op.drop_table("terrains")
