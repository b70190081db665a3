"""terrains: one unnamed row per segments, kept so by a unique index (issue 32)

- uq_terrains_inline_key: a unique index on terrains.key WHERE name IS NULL (partial, on SQLite and Postgres). Two
  requests storing the same new inline terrain at once each stored a row (a look-up, then an insert: no key
  decided); now the second insert fails and its store reads back the first's row (db/repositories/terrains.py).
  Partial: a named terrain may have an unnamed one's segments, or another named one's (a preset's sent inline is
  the preset's row; a terrain sent inline first and stored under a name later is two rows, as before).
- Unnamed rows sharing a key already (stored before this revision) are merged: the lowest id is kept as it is, the
  plans and executions that name another are pointed at it, and the others are deleted. Each merged row had the
  same segments (its key), so what ran on it ran on the ground it now names.

The downgrade drops the index; the rows merged stay merged (what they held is the kept row's ground).

Revision ID: 0016
Revises: 0015
Create Date: 2026-12-18
"""

import sqlalchemy as sa
from alembic import op

revision = "0016"
down_revision = "0015"
branch_labels = None
depends_on = None

INDEX = "uq_terrains_inline_key"
USERS = ("plans", "executions")  # the tables whose terrain_id names a terrain (migration 0013)


def _merge_duplicates(conn) -> None:
    terrains = sa.table("terrains", sa.column("id", sa.Integer), sa.column("name", sa.String),
                        sa.column("key", sa.String))
    unnamed = terrains.c.name.is_(None)
    keys = sa.select(terrains.c.key).where(unnamed).group_by(terrains.c.key).having(sa.func.count() > 1)
    for (key,) in conn.execute(keys).all():
        ids = conn.execute(sa.select(terrains.c.id).where(unnamed, terrains.c.key == key)
                           .order_by(terrains.c.id)).scalars().all()
        keep, others = ids[0], ids[1:]
        for name in USERS:
            users = sa.table(name, sa.column("terrain_id", sa.Integer))
            conn.execute(users.update().where(users.c.terrain_id.in_(others)).values(terrain_id=keep))
        conn.execute(terrains.delete().where(terrains.c.id.in_(others)))


def upgrade() -> None:
    _merge_duplicates(op.get_bind())
    op.create_index(INDEX, "terrains", ["key"], unique=True, sqlite_where=sa.text("name IS NULL"),
                    postgresql_where=sa.text("name IS NULL"))


def downgrade() -> None:
    # SQLite does not roll a DROP INDEX back when a revision below refuses its downgrade (0012's check): the next
    # attempt finds it gone, so it looks first (as 0014's and 0015's steps do)
    if INDEX in {ix["name"] for ix in sa.inspect(op.get_bind()).get_indexes("terrains")}:
        op.drop_index(INDEX, "terrains")
