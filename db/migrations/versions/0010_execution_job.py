"""executions.job_id: the execute job that stored an execution, one execution per job (unique)

An execute job's driver may run twice (a Ray task retried after its insert, a runner's take-over): its
execution is inserted keyed by the job's id, insert-or-ignore, so the second run stores nothing. The
executions already stored by execute jobs are keyed from their job's result ({"execution_id": id});
executions run in a request (no job) keep job_id NULL, which the unique constraint allows any number of.

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-17
"""

import json

import sqlalchemy as sa
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("executions") as batch:
        batch.add_column(sa.Column("job_id", sa.Integer(), nullable=True))
        batch.create_unique_constraint("uq_executions_job_id", ["job_id"])
        batch.create_foreign_key("fk_executions_job_id", "jobs", ["job_id"], ["id"], ondelete="SET NULL")
    conn = op.get_bind()
    keyed: set[int] = set()
    for job_id, result in conn.execute(sa.text("SELECT id, result FROM jobs WHERE kind = 'execute' ORDER BY id")):
        if isinstance(result, str):  # SQLite hands JSON back as text
            result = json.loads(result)
        eid = (result or {}).get("execution_id")
        if eid is None or eid in keyed:
            continue
        keyed.add(eid)
        conn.execute(sa.text("UPDATE executions SET job_id = :j WHERE id = :e"), {"j": job_id, "e": eid})


def downgrade() -> None:
    with op.batch_alter_table("executions") as batch:
        batch.drop_constraint("fk_executions_job_id", type_="foreignkey")
        batch.drop_constraint("uq_executions_job_id", type_="unique")
        batch.drop_column("job_id")
