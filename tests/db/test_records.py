"""The sample's fields are written once (db.records.SolvedSample): everything else that lists them
is derived from it or checked against it here."""

import dataclasses
import typing

from sqlalchemy import create_engine, inspect

from db.models import Sample
from db.records import EXPORT_COLUMNS, SAMPLE_COLUMNS, SOLVED_COLUMNS, ExportRow, SampleRecord, SolvedSample
from db.session import upgrade
from workers.trajopt import SolveResult

ROW_IDS = {"id", "job_id", "fixed_point_id", "created_at"}
#: The view's own names for a few columns (it is what `sqlite3`/`psql` users read).
VIEW_ALIASES = {"mcot": "step_mcot", "fixed_xdot": None, "fixed_y": None, "job_id": None}


def _nullable(annotation: str) -> bool:
    return "None" in annotation


def test_the_orm_model_has_exactly_the_sample_columns_with_their_nullability():
    columns = {c.key: c for c in Sample.__table__.columns}
    assert set(columns) == ROW_IDS | set(SAMPLE_COLUMNS)
    for f in dataclasses.fields(SampleRecord):
        if f.name in columns and f.name not in ROW_IDS:
            assert columns[f.name].nullable == _nullable(f.type), f.name


def test_solve_result_record_and_export_row_derive_from_the_one_definition():
    solved = [f.name for f in dataclasses.fields(SolvedSample)]
    assert tuple(solved) == SOLVED_COLUMNS and SAMPLE_COLUMNS == SOLVED_COLUMNS + ("worker",)
    assert [f.name for f in dataclasses.fields(SolveResult)] == solved + ["starts"]
    assert issubclass(SolveResult, SolvedSample) and issubclass(SampleRecord, SolvedSample)
    assert EXPORT_COLUMNS == ("job_id", "fixed_xdot", "fixed_y", "theta_star") + SAMPLE_COLUMNS
    assert typing.get_type_hints(ExportRow)  # the derived row's types resolve


def test_the_view_shows_sample_columns_under_their_own_or_stated_names(tmp_path):
    engine = create_engine(f"sqlite:///{tmp_path / 'v.db'}")
    upgrade(engine)
    view = [c["name"] for c in inspect(engine).get_columns("optimisation_table")]
    unknown = [c for c in view if c not in SOLVED_COLUMNS and c not in VIEW_ALIASES]
    assert unknown == []
    assert all(VIEW_ALIASES[c] in SOLVED_COLUMNS for c in view if VIEW_ALIASES.get(c))
    engine.dispose()
