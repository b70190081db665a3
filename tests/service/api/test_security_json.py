"""The JSON-depth guard reads every POST body before authentication: it must take time linear in the
body, whatever the body holds, and count the same depths as a parser on valid JSON."""

from __future__ import annotations

import json
import random
import subprocess
import sys

from service.api.body_limits import json_depth

MIB = 1 << 20


def parsed_depth(value) -> int:
    """The depth by the parsed value itself (the independent truth): containers add a level."""
    if isinstance(value, dict):
        return 1 + max((parsed_depth(v) for v in value.values()), default=0)
    if isinstance(value, list):
        return 1 + max((parsed_depth(v) for v in value), default=0)
    return 0


def random_document(rng: random.Random, depth: int):
    """Nested lists and objects whose strings hold brackets, quotes and backslashes (text, not nesting)."""
    if depth == 0:
        return rng.choice(['a"]}', "\\", '\\"[{', "plain", 1.5, None, True, '"\\\\"', "\u00e9["])
    children = [random_document(rng, rng.randrange(depth)) for _ in range(rng.randrange(1, 4))]
    children.append(random_document(rng, depth - 1))
    if rng.random() < 0.5:
        return children
    return {f'k{i}"]\\': c for i, c in enumerate(children)}


def test_the_depths_are_a_parsers_on_valid_json():
    rng = random.Random(28)
    for _ in range(300):
        doc = random_document(rng, rng.randrange(0, 12))
        body = json.dumps(doc, ensure_ascii=rng.random() < 0.5).encode()
        assert json_depth(body) == parsed_depth(doc), body


def test_an_unterminated_string_of_escaped_quotes_at_the_size_limit_is_one_pass():
    """The attack body: `"\\"\\"\\"...` of 1 MiB. The quadratic expression of 4720097 took 18.9 s at 64 KiB
    and would take over an hour here; the linear pass took 0.28 s in bench/security.py. Run in a
    process of its own, so a regression is a timeout of this test (60 s: 200 times the measured time),
    not a suite that hangs: the regex holds the GIL and no thread could stop it."""
    code = ("import sys; from service.api.body_limits import json_depth; "
            f"body = b'\"' + b'\\\\\"' * ({MIB} // 2 - 2) + b'[[['; "
            "assert len(body) == " f"{MIB}; print(json_depth(body))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "0"  # the whole body is one (unterminated) string: no nesting


def test_a_string_left_open_still_hides_its_brackets_and_a_lone_backslash_ends_it():
    assert json_depth(b'["[[[[') == 1
    assert json_depth(b'[["\\') == 2
    assert json_depth(b'[["\\"]]') == 2  # the quote is escaped: the string runs on
    assert json_depth(b'[["\\\\"]]') == 2  # the backslash is escaped: the string ends, then the brackets close
    assert json_depth(b'[["\\\\",[[]]]]') == 4
