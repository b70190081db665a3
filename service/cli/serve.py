"""`hopper serve`: the REST API under uvicorn."""

from __future__ import annotations

import click

from service.cli.common import db_option, settings_from


def register(cli: click.Group) -> None:
    @cli.command(short_help='Start the REST API under uvicorn.')
    @click.option("--host", default="127.0.0.1", show_default=True)
    @click.option("--port", type=click.IntRange(0, 65535), default=8000, show_default=True)
    @db_option
    def serve(host, port, db_url) -> None:
        """Start the REST API (FastAPI under uvicorn); OpenAPI docs at /docs."""
        import uvicorn

        from service.api.app import create_app

        uvicorn.run(create_app(settings_from(database_url=db_url)), host=host, port=port, log_level="info",
                    timeout_graceful_shutdown=10)
