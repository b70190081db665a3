"""The terrains table: the ground plans and executions ran on. Segments come validated (workers/model/terrain
checks them before a use case stores them; db imports nothing of workers). A named terrain is one row per name; a
terrain sent inline (no name) is the row of its segments (their key), a named one's when it has them, found again
when it is sent again. One unnamed row per key (a unique index, migration 0016): of two requests storing the same new
segments at once, the second insert fails and reads the first's row back."""

from __future__ import annotations

from sqlalchemy import delete, func, select
from sqlalchemy.exc import IntegrityError

from db.errors import AlreadyExists
from db.models import Execution, Plan, Terrain
from db.records import TerrainRecord
from db.terrain_spec import canonical_segments, on_terrain, segments_key
from db.transaction import Repository


def _name_taken(exc: IntegrityError) -> bool:
    text = str(exc.orig)
    return "uq_terrains_name" in text or "terrains.name" in text


def _key_taken(exc: IntegrityError) -> bool:
    """The unnamed row of these segments is stored already (Postgres names the index, SQLite the column)."""
    text = str(exc.orig)
    return "uq_terrains_inline_key" in text or "terrains.key" in text


class TerrainRepository(Repository):
    def add(self, segments, *, name: str | None = None, kind: str | None = None, options: dict | None = None,
            description: str = "") -> TerrainRecord:
        """Store a terrain; AlreadyExists when its name is taken (the unique name decides: of two processes adding
        one name only one succeeds). Unnamed, the stored unnamed row of these segments when there is one: the unique
        key decides, so of two processes adding the same segments at once both answer the one row."""
        segs = canonical_segments(segments)
        values = dict(name=name, key=segments_key(segs), n_segments=len(segs), segments=segs, kind=kind,
                      options=options, description=description)

        def fn(s):
            row = Terrain(**values)
            s.add(row)
            s.flush()
            return TerrainRecord.from_orm(row)

        try:
            return self.tx.run(fn, retry=False)  # an insert is not idempotent
        except IntegrityError as exc:
            if name is not None and _name_taken(exc):
                raise AlreadyExists("terrain", name) from exc
            if name is None and _key_taken(exc):  # the other insert has committed (Postgres waits for it to)
                found = self._unnamed(values["key"])
                if found is not None:
                    return found
            raise

    def _unnamed(self, key: str) -> TerrainRecord | None:
        q = select(Terrain).where(Terrain.key == key, Terrain.name.is_(None))
        return self.tx.run(lambda s: (lambda r: TerrainRecord.from_orm(r) if r else None)(s.scalars(q).first()))

    def find(self, segments) -> TerrainRecord | None:
        """The stored terrain of these segments, named or not: a named one first, then the oldest (the stairs
        preset's segments sent inline are the preset's row, as a trial expected)."""
        q = (select(Terrain).where(Terrain.key == segments_key(segments))
             .order_by(Terrain.name.is_(None), Terrain.id).limit(1))
        return self.tx.run(lambda s: (lambda r: TerrainRecord.from_orm(r) if r else None)(s.scalars(q).first()))

    def inline(self, segments, *, description: str = "") -> TerrainRecord:
        """The stored terrain of these segments (find), else a new unnamed row: of two requests storing new segments
        at once, one adds it and the other answers it (add)."""
        found = self.find(segments)
        return found if found is not None else self.add(segments, description=description)

    def named(self, name: str, segments, *, kind: str | None = None, options: dict | None = None,
              description: str = "") -> TerrainRecord:
        """The terrain called `name`: the one stored, else these segments stored under it (a preset on its first
        use; two processes storing one preset at once both get the one row)."""
        found = self.get(name)
        if found is not None:
            return found
        try:
            return self.add(segments, name=name, kind=kind, options=options, description=description)
        except AlreadyExists:
            return self.get(name)

    def get(self, name: str) -> TerrainRecord | None:
        q = select(Terrain).where(Terrain.name == name)
        return self.tx.run(lambda s: (lambda r: TerrainRecord.from_orm(r) if r else None)(s.scalars(q).first()))

    def get_id(self, terrain_id: int) -> TerrainRecord | None:
        return self._by_id(Terrain, terrain_id, TerrainRecord.from_orm)

    def list(self, *, limit: int = 100, offset: int = 0) -> list[TerrainRecord]:
        q = select(Terrain).order_by(Terrain.id).limit(limit).offset(offset)
        return self.tx.run(lambda s: [TerrainRecord.from_orm(t) for t in s.scalars(q)])

    def count(self) -> int:
        return self.tx.run(lambda s: int(s.scalar(select(func.count(Terrain.id)))))

    def usage(self, terrain_id: int) -> dict[str, int]:
        """Plans and executions that ran on it (the tables without any left out); flat's include those stored
        without a terrain, as the listings' `?terrain=flat` does (db.terrain_spec.on_terrain)."""
        def fn(s):
            counts = {t: int(s.scalar(select(func.count()).select_from(m).where(on_terrain(m, terrain_id))))
                      for t, m in (("plans", Plan), ("executions", Execution))}
            return {t: n for t, n in counts.items() if n}

        return self.tx.run(fn)

    def delete(self, terrain_id: int, *, shown: int = 10) -> dict[str, list[int]] | None:
        """Delete a terrain no plan or execution ran on, in one transaction (its row locked on Postgres: a plan
        stored on it meanwhile waits, then fails its foreign key, or holds it). None when there is no such terrain;
        else the ids of the plans and executions that use it (the first `shown` per table), empty when deleted."""
        def fn(s):
            if s.get(Terrain, terrain_id, with_for_update=self.tx.dialect == "postgresql") is None:
                return None
            users = {}
            for t, m in (("plans", Plan), ("executions", Execution)):
                ids = [int(i) for i in s.scalars(select(m.id).where(m.terrain_id == terrain_id).order_by(m.id)
                                                 .limit(shown))]
                if ids:
                    users[t] = ids
            if not users:
                s.execute(delete(Terrain).where(Terrain.id == terrain_id))
            return users

        return self.tx.run(fn, retry=False)
