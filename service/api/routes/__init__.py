"""One module per topic; each route parses, calls one use case and renders."""

from starlette.convertors import register_url_convertor

from service.api.convertors import IdConvertor, TerrainNameConvertor

register_url_convertor("id", IdConvertor())  # {job_id:id}: a row id of at most 10 digits, before any route is made
register_url_convertor("terrain_name", TerrainNameConvertor())  # {name:terrain_name}: not /terrains/presets
