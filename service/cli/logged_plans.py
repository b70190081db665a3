"""`hopper plans list|show`: the logged plans, as GET /plans and GET /plans/{id} answer them (the same use cases)."""

from __future__ import annotations

import click

from service.cli.common import build, db_option, json_option, open_ctx
from service.cli.plans import print_plan
from service.cli.render import echo_json, table, when
from service.cli.robots import robot_filter_option
from service.cli.terrains import print_terrain_plan
from service.usecases import plans
from service.usecases.robots import robot_names
from service.usecases.terrains import terrain_names


def _terrain(p, names: dict[int, str | None]) -> str:
    """A listed plan's terrain: flat (none), else its id and its name when it has one."""
    if p.terrain_id is None:
        return "flat"
    name = names.get(p.terrain_id)
    return f"{p.terrain_id} {name}" if name else str(p.terrain_id)


def register(cli: click.Group) -> None:
    @cli.group("plans", short_help="The logged plans: list, show.")
    def plans_group() -> None:
        """The plans `hopper plan`, `hopper execute`, the REST API and the dashboard made, as GET /plans lists them."""

    @plans_group.command("list", short_help="List the logged plans, newest first.")
    @click.option("--limit", type=int, help="newest N (default 100)")
    @click.option("--offset", type=int, help="skip the newest N (default 0)")
    @robot_filter_option
    @click.option("--terrain", metavar="ID|NAME", help="only the plans on this terrain (flat: also those made "
                  "without one)")
    @db_option
    @json_option
    def plans_list(limit, offset, robot, terrain, db_url, as_json) -> None:
        query = build(plans.PlansQuery, {"limit": "--limit", "offset": "--offset", "robot": "--robot",
                                         "terrain": "--terrain"},
                      limit=limit, offset=offset, robot=robot, terrain=terrain)
        ctx = open_ctx(db_url)
        page = plans.list_plans(ctx, query)
        if as_json:
            return echo_json(page)
        robots = robot_names(ctx)
        grounds = terrain_names(ctx, {p.terrain_id for p in page.items if p.terrain_id is not None})
        shown = f"{len(page.items)} of {page.total}" if len(page.items) < page.total else f"{page.total}"
        table(f"plans ({shown}; newest first; one in full: hopper plans show ID)",
              ("id", "created", "robot", "terrain", "planner", "status", "steps", "elapsed ms"),
              [(p.id, when(p.created_at), robots.get(p.robot_id, p.robot_id), _terrain(p, grounds), p.planner or "-",
                p.status, p.n_steps, f"{p.elapsed_ms:.1f}" if p.elapsed_ms is not None else "-")
               for p in page.items], justify="left")

    @plans_group.command("show", short_help="Show one logged plan, as hopper plan printed it.")
    @click.argument("plan_id", type=click.IntRange(min=1), metavar="ID")
    @db_option
    @json_option
    def plans_show(plan_id, db_url, as_json) -> None:
        """A logged plan: its steps (on a terrain, each foothold), its verification and advice."""
        out = plans.get_plan(open_ctx(db_url), plan_id)
        if as_json:
            return echo_json(out.model_dump(mode="json", exclude={"tree", "request"}))
        print_terrain_plan(out) if isinstance(out, plans.TerrainPlanOutcome) else print_plan(out)
