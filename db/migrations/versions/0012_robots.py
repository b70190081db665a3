"""robots: a robot is a stored entity, and everything computed belongs to one

- table robots (a unique name, the model, actuator limits, ROA semi-axes, planning box), holding the
  paper's hopper as id 1, "paper", with the numbers of workers/model/robot.PAPER written out here (a
  migration imports nothing that can change after it; tests/db/test_robots.py checks they are PAPER's)
- robot_id (non-null, FK robots.id, indexed) on jobs, fixed_points, policies, plans, executions,
  benchmarks and funnels; every row already stored is the paper's (1). Samples belong to a robot
  through their job.
- fixed_points are keyed by (robot_id, xdot, y, params_key): two robots of one model (another box or
  other bounds) each keep their own limit cycles, so a robot's listing never shows another's

SQLite cannot add a REFERENCES column with a non-null default while foreign keys are on, and a table
rebuild (batch mode) with them on would cascade its DROP to the rows that point at it: db.session runs
the migrations with foreign keys off (and checks them before committing); this revision refuses to run
otherwise.

Revision ID: 0012
Revises: 0011
Create Date: 2026-12-17
"""

import importlib.util
from datetime import datetime, timezone
from pathlib import Path

import sqlalchemy as sa
from alembic import op

revision = "0012"
down_revision = "0011"
branch_labels = None
depends_on = None

#: The tables whose rows belong to a robot.
TABLES = ("jobs", "fixed_points", "policies", "plans", "executions", "benchmarks", "funnels")

#: The paper's hopper as workers/model/robot.PAPER has it (../shared/reference/README.md).
PAPER = dict(id=1, name="paper", m=80.0, g=10.0, l0=1.0, k=32000.0, eps=0.01, t_max=2.0, theta_min=-0.5,
             theta_max=1.0, p_c_max=10000.0, p_r_max=10000.0, s1=1.0, s2=0.3, xdot_min=0.0, xdot_max=7.0,
             y_min=1.0, y_max=2.0,
             description="The paper's hopper: 80 kg, 1 m leg, 32 kN/m spring, g = 10 "
                         "(../shared/reference/README.md).")

NUMBERS = ("m", "g", "l0", "k", "eps", "t_max", "theta_min", "theta_max", "p_c_max", "p_r_max", "s1", "s2",
           "xdot_min", "xdot_max", "y_min", "y_max")


def _view_of_0003() -> str:
    """The optimisation_table view as 0003 made it (it reads fixed_points, which SQLite rebuilds below)."""
    spec = importlib.util.spec_from_file_location("revision_0003", Path(__file__).with_name("0003_names_that_say.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.VIEW


def _require_foreign_keys_off(conn) -> None:
    if conn.dialect.name == "sqlite" and conn.exec_driver_sql("PRAGMA foreign_keys").scalar():
        raise RuntimeError("migration 0012 needs SQLite's foreign keys off (a table rebuild would cascade its "
                           "DROP): run it through `hopper db upgrade` (db.session.upgrade)")


def upgrade() -> None:
    conn = op.get_bind()
    _require_foreign_keys_off(conn)
    robots = op.create_table(
        "robots",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("name", sa.String(40), nullable=False),
        *[sa.Column(n, sa.Float(), nullable=False) for n in NUMBERS],
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.UniqueConstraint("name", name="uq_robots_name"),
    )
    op.bulk_insert(robots, [{**PAPER, "created_at": datetime.now(timezone.utc)}])
    if conn.dialect.name == "postgresql":  # id 1 was given: the sequence must not hand it out again
        op.execute("SELECT setval(pg_get_serial_sequence('robots', 'id'), (SELECT max(id) FROM robots))")

    for table in TABLES:
        if table == "fixed_points":
            continue
        if conn.dialect.name == "sqlite":  # ADD COLUMN: no rebuild of a table others point at
            op.execute(f"ALTER TABLE {table} ADD COLUMN robot_id INTEGER NOT NULL DEFAULT 1 "
                       f"CONSTRAINT fk_{table}_robot_id REFERENCES robots (id)")
        else:
            op.add_column(table, sa.Column("robot_id", sa.Integer(), nullable=False, server_default="1"))
            op.create_foreign_key(f"fk_{table}_robot_id", table, "robots", ["robot_id"], ["id"])
        op.create_index(f"ix_{table}_robot_id", table, ["robot_id"])

    # fixed_points: the column and a key that includes it (SQLite rebuilds the table; the view reads it)
    if conn.dialect.name == "sqlite":
        op.execute("DROP VIEW optimisation_table")
    with op.batch_alter_table("fixed_points") as batch:
        batch.add_column(sa.Column("robot_id", sa.Integer(), nullable=False, server_default="1"))
        batch.create_foreign_key("fk_fixed_points_robot_id", "robots", ["robot_id"], ["id"])
        batch.drop_constraint("uq_fixed_points_state_params", type_="unique")
        batch.create_unique_constraint("uq_fixed_points_robot_state_params", ["robot_id", "xdot", "y", "params_key"])
        batch.create_index("ix_fixed_points_robot_id", ["robot_id"])
    if conn.dialect.name == "sqlite":
        op.execute(_view_of_0003())


def downgrade() -> None:
    conn = op.get_bind()
    _require_foreign_keys_off(conn)
    others = [t for t in TABLES if conn.execute(sa.text(f"SELECT 1 FROM {t} WHERE robot_id <> 1 LIMIT 1")).first()]
    if others:  # 0011 has no robots: their rows would silently become the paper's
        raise RuntimeError(f"cannot downgrade below 0012: {', '.join(others)} hold rows of robots other than "
                           f"paper; delete them first")
    if conn.dialect.name == "sqlite":
        op.execute("DROP VIEW optimisation_table")
    for table in TABLES:
        with op.batch_alter_table(table) as batch:
            batch.drop_index(f"ix_{table}_robot_id")
            if table == "fixed_points":
                batch.drop_constraint("uq_fixed_points_robot_state_params", type_="unique")
                batch.create_unique_constraint("uq_fixed_points_state_params", ["xdot", "y", "params_key"])
            if conn.dialect.name != "sqlite" or table == "fixed_points":  # (SQLite reflects no name of an inline one)
                batch.drop_constraint(f"fk_{table}_robot_id", type_="foreignkey")
            batch.drop_column("robot_id")
    if conn.dialect.name == "sqlite":
        op.execute(_view_of_0003())
    op.drop_table("robots")
