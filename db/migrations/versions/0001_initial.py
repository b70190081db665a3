"""jobs, fixed_points, samples, policies, plans and the optimisation_table view

Revision ID: 0001
Revises:
Create Date: 2026-12-13
"""

import sqlalchemy as sa
from alembic import op

# The view as this revision made it (0003 redefines it): a migration never reads today's models.
OPTIMISATION_TABLE_VIEW = """
CREATE VIEW optimisation_table AS
SELECT fp.xdot AS fixed_xdot, fp.y AS fixed_y, s.xdot AS xdot, s.y AS y,
       s.theta AS theta, s.p_c AS p_c, s.p_r AS p_r, s.next_xdot AS next_xdot, s.next_y AS next_y,
       s.mcot AS mcot, s.feasible AS feasible, s.job_id AS job_id
FROM samples s JOIN fixed_points fp ON fp.id = s.fixed_point_id
"""

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None

TZ = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "jobs",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("kind", sa.String(16), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("parameters", sa.JSON, nullable=False),
        sa.Column("n_total", sa.Integer, nullable=False),
        sa.Column("n_done", sa.Integer, nullable=False),
        sa.Column("n_failed", sa.Integer, nullable=False),
        sa.Column("created_at", TZ, nullable=False),
        sa.Column("started_at", TZ),
        sa.Column("finished_at", TZ),
        sa.Column("updated_at", TZ, nullable=False),
        sa.Column("error", sa.Text),
        sa.Column("result", sa.JSON),
    )
    op.create_table(
        "fixed_points",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("xdot", sa.Float, nullable=False),
        sa.Column("y", sa.Float, nullable=False),
        sa.Column("theta_star", sa.Float, nullable=False),
        sa.Column("mcot", sa.Float, nullable=False),
        sa.Column("params_key", sa.String(64), nullable=False),
        sa.Column("params", sa.JSON, nullable=False),
        sa.Column("created_at", TZ, nullable=False),
        sa.UniqueConstraint("xdot", "y", "params_key", name="uq_fixed_points_state_params"),
    )
    op.create_table(
        "samples",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("job_id", sa.Integer, sa.ForeignKey("jobs.id", ondelete="CASCADE"), nullable=False),
        sa.Column("fixed_point_id", sa.Integer, sa.ForeignKey("fixed_points.id"), nullable=False),
        sa.Column("ic_index", sa.Integer, nullable=False),
        sa.Column("level", sa.Float),
        sa.Column("angle_index", sa.Integer),
        sa.Column("xdot", sa.Float, nullable=False),
        sa.Column("y", sa.Float, nullable=False),
        sa.Column("theta", sa.Float, nullable=False),
        sa.Column("p_c", sa.Float, nullable=False),
        sa.Column("p_r", sa.Float, nullable=False),
        sa.Column("next_xdot", sa.Float),
        sa.Column("next_y", sa.Float),
        sa.Column("v_k", sa.Float, nullable=False),
        sa.Column("v_next", sa.Float),
        sa.Column("mcot", sa.Float),
        sa.Column("feasible", sa.Boolean, nullable=False),
        sa.Column("status", sa.String(32), nullable=False),
        sa.Column("message", sa.Text, nullable=False),
        sa.Column("nit", sa.Integer, nullable=False),
        sa.Column("nfev", sa.Integer, nullable=False),
        sa.Column("solve_time", sa.Float, nullable=False),
        sa.Column("worker", sa.String(128)),
        sa.Column("created_at", TZ, nullable=False),
        sa.UniqueConstraint("job_id", "fixed_point_id", "ic_index", name="uq_samples_job_fp_ic"),
    )
    op.create_index("ix_samples_job_id", "samples", ["job_id"])
    op.create_index("ix_samples_fixed_point_id", "samples", ["fixed_point_id"])
    op.create_table(
        "policies",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("created_at", TZ, nullable=False),
        sa.Column("job_id", sa.Integer, sa.ForeignKey("jobs.id", ondelete="SET NULL")),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("path", sa.Text),
        sa.Column("n_rows", sa.Integer, nullable=False),
        sa.Column("meta", sa.JSON, nullable=False),
        sa.Column("checkpoint", sa.LargeBinary, nullable=False),
        sa.Column("valid", sa.Boolean, nullable=False),
    )
    op.create_table(
        "plans",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("created_at", TZ, nullable=False),
        sa.Column("policy_id", sa.Integer, sa.ForeignKey("policies.id", ondelete="SET NULL")),
        sa.Column("found", sa.Boolean, nullable=False),
        sa.Column("status", sa.String(32), nullable=False),
        sa.Column("n_steps", sa.Integer, nullable=False),
        sa.Column("request", sa.JSON, nullable=False),
        sa.Column("result", sa.JSON, nullable=False),
    )
    op.execute(OPTIMISATION_TABLE_VIEW)


def downgrade() -> None:
    op.execute("DROP VIEW optimisation_table")
    for table in ("plans", "policies", "samples", "fixed_points", "jobs"):
        op.drop_table(table)
