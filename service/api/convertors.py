"""Path parameters' types: a row id as a route's path holds it, a terrain's name."""

from starlette.convertors import Convertor


class IdConvertor(Convertor):
    """A row id in a path: 1 to 10 digits (2^31 - 1 has 10), so a 5000-digit number never reaches
    int() (Python refuses more than 4300 digits: a 500 before); a longer one matches no route (404),
    and the Id annotation answers 422 for 10 digits beyond the store's integers."""

    regex = "[0-9]{1,10}"

    def convert(self, value: str) -> int:
        return int(value)

    def to_string(self, value: int) -> str:
        return str(int(value))


class TerrainNameConvertor(Convertor):
    """A terrain's name in a path: any segment but "presets", which GET /terrains/presets answers (no terrain may
    take it), so /terrains/presets is that route's alone and answers only its method (DELETE there is a 405, not a
    delete of a terrain named so). The name's own rule is the route's Path pattern (422)."""

    regex = "(?!presets$)[^/]+"

    def convert(self, value: str) -> str:
        return value

    def to_string(self, value: str) -> str:
        return value
