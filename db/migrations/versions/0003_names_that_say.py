"""names that say what they hold; the view shows where each row sits and how it ended

- jobs.n_failed -> n_infeasible (it counts rows done but infeasible, not failures of the work)
- fixed_points.mcot -> cycle_mcot (the limit cycle's cost), samples.mcot -> step_mcot (the step's)
- policies.job_id -> train_job_id (the training job), and policies.trained_on (the optimisation
  jobs whose rows it was fitted to; before this only inside meta), filled from meta
- optimisation_table keeps its columns and gains ic_index, level, angle_index, v_k, v_next, status

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-14
"""

import importlib.util
import json
from pathlib import Path

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None

#: (table, old name, new name); RENAME COLUMN is plain SQL on Postgres and SQLite >= 3.25
RENAMES = [("jobs", "n_failed", "n_infeasible"), ("fixed_points", "mcot", "cycle_mcot"),
           ("samples", "mcot", "step_mcot"), ("policies", "job_id", "train_job_id")]

VIEW = """
CREATE VIEW optimisation_table AS
SELECT fp.xdot AS fixed_xdot, fp.y AS fixed_y, s.xdot AS xdot, s.y AS y,
       s.theta AS theta, s.p_c AS p_c, s.p_r AS p_r, s.next_xdot AS next_xdot, s.next_y AS next_y,
       s.step_mcot AS mcot, s.feasible AS feasible, s.job_id AS job_id,
       s.ic_index AS ic_index, s.level AS level, s.angle_index AS angle_index, s.v_k AS v_k,
       s.v_next AS v_next, s.status AS status
FROM samples s JOIN fixed_points fp ON fp.id = s.fixed_point_id
"""

def _view_of_0001() -> str:
    """The view as 0001 made it, read from that revision (one copy of it)."""
    spec = importlib.util.spec_from_file_location("revision_0001", Path(__file__).with_name("0001_initial.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.OPTIMISATION_TABLE_VIEW


def upgrade() -> None:
    op.execute("DROP VIEW optimisation_table")  # it names columns renamed below
    for table, old, new in RENAMES:
        op.execute(f"ALTER TABLE {table} RENAME COLUMN {old} TO {new}")
    op.add_column("policies", sa.Column("trained_on", sa.JSON, nullable=True))
    conn = op.get_bind()
    policies = sa.table("policies", sa.column("id", sa.Integer), sa.column("meta", sa.JSON),
                        sa.column("trained_on", sa.JSON))
    for pid, meta in conn.execute(sa.select(policies.c.id, policies.c.meta)).all():
        meta = json.loads(meta) if isinstance(meta, str) else (meta or {})
        ids = [int(j) for j in (meta.get("trained_on") or {}).get("job_ids", [])]
        conn.execute(policies.update().where(policies.c.id == pid).values(trained_on=ids))
    op.execute(VIEW)


def downgrade() -> None:
    op.execute("DROP VIEW optimisation_table")
    # plain DROP COLUMN (SQLite >= 3.35): a batch rebuild would drop the table, and with foreign
    # keys on, SQLite would first null every plan's and execution's policy_id
    op.execute("ALTER TABLE policies DROP COLUMN trained_on")
    for table, old, new in RENAMES:
        op.execute(f"ALTER TABLE {table} RENAME COLUMN {new} TO {old}")
    op.execute(_view_of_0001())
