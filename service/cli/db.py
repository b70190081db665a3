"""`hopper db ...`: migrate, count, export, check the result store."""

from __future__ import annotations

import click

from db.records import EXPORT_COLUMNS
from service.cli.common import build, db_option, json_option, open_ctx, output_option, parse_pair, settings_from
from service.cli.render import echo_json, emit_csv
from service.usecases import database, inspection
from service.usecases.errors import InvalidRequest


def register(cli: click.Group) -> None:
    @cli.group(short_help='The result store: migrate, inspect, export, check.')
    def db() -> None:
        """The result store: migrate, inspect, export, check."""

    @db.command("upgrade", short_help='Migrate the database to the newest schema.')
    @db_option
    def db_upgrade(db_url: str | None) -> None:
        """Apply the Alembic migrations (the embedded SQLite database is migrated on first use)."""
        url, revision = database.upgrade(settings_from(database_url=db_url))
        click.echo(f"{url}: at revision {revision}")

    @db.command("stats", short_help='Row counts of every table.')
    @db_option
    @json_option
    def db_stats(db_url: str | None, as_json: bool) -> None:
        """Row counts of every table."""
        ctx = open_ctx(db_url)
        st = inspection.stats(ctx)
        if as_json:
            return echo_json({"url": ctx.store.safe_url, **st.model_dump(mode="json")})
        for k, v in {"url": ctx.store.safe_url, **st.model_dump()}.items():
            click.echo(f"{k:>17}: {v}")

    @db.command("export", short_help='Export the optimisation table as CSV.')
    @db_option
    @click.option("--job", "job_id", type=int, help="only this job's rows")
    @click.option("--fixed-point-id", type=int, help="only this fixed point's rows")
    @click.option("--fixed-point", "fixed_point", metavar="XDOT,Y", help="only the fixed point at these coordinates")
    @click.option("--feasible-only", is_flag=True, help="only feasible rows")
    @click.option("--infeasible-only", is_flag=True, help="only infeasible rows")
    @click.option("--level", type=float, help="only this level set of V (0: the centre rows)")
    @click.option("--robot", default=None, metavar="NAME", help="only the rows of this robot's jobs (default: all)")
    @output_option("--output", "output_path", help="file to write (default: stdout)")
    def db_export(db_url, job_id, fixed_point_id, fixed_point, feasible_only, infeasible_only, level, robot,
                  output_path) -> None:
        """The samples joined with their fixed points, as CSV (the filters of GET /samples.csv)."""
        if feasible_only and infeasible_only:
            raise InvalidRequest("--feasible-only and --infeasible-only exclude each other")
        fx, fy = parse_pair(fixed_point, "--fixed-point") if fixed_point else (None, None)
        q = build(inspection.ExportQuery, {"job_id": "--job", "fixed_point_id": "--fixed-point-id",
                                           "fixed_xdot": "--fixed-point", "fixed_y": "--fixed-point",
                                           "level": "--level"},
                  robot=robot, job_id=job_id, fixed_point_id=fixed_point_id, fixed_xdot=fx, fixed_y=fy, level=level,
                  feasible=True if feasible_only else False if infeasible_only else None)
        emit_csv(output_path, EXPORT_COLUMNS, inspection.export_rows(open_ctx(db_url), q))

    @db.command("check", short_help='Check that what is stored is consistent and true.')
    @db_option
    @json_option
    def db_check(db_url: str | None, as_json: bool) -> None:
        """Check the store: counters equal rows, no orphans, theta* reproduces every cycle, every
        feasible row re-simulates within its decay bound, every policy matches its sha256. Exit 1 on a failure."""
        report = database.check_store(open_ctx(db_url))
        if as_json:
            echo_json(report)
        else:
            for item in report.items:
                mark = "ok  " if item.ok else "FAIL"
                note = f" ({item.note})" if item.note else ""
                click.echo(f"{mark} {item.name}: {item.checked} checked, {item.n_failed} failed{note}")
                for f in item.failures:
                    click.echo(f"       {f}")
        if not report.ok:
            raise SystemExit(1)
