"""The figure cache is bounded in bytes (issue 28: 70 plan ids evicted a 64-entry cache, and 64
animations could hold any amount of memory)."""

from service.usecases.context import Drawn


def _counting(drawn: Drawn, size: int):
    calls = []

    def get(key):
        return drawn.get(key, lambda: calls.append(key) or bytes(size))
    return get, calls


def test_seventy_small_figures_stay_drawn_once():
    get, calls = _counting(Drawn(), 1000)  # the default bound (64 MiB): on 4720097, 64 entries
    for _ in range(2):
        for plan_id in range(70):
            assert len(get(("plan", plan_id))) == 1000
    assert calls == [("plan", i) for i in range(70)]  # the second pass came from the cache


def test_the_least_recently_used_go_first_beyond_the_bound():
    d = Drawn(max_bytes=3000)
    get, calls = _counting(d, 1000)
    for k in "abc":
        get(k)
    get("a")  # a is now the newest
    get("d")  # 4000 bytes: b, the least recently used, goes
    assert d.held == 3000
    calls.clear()
    for k in "acd":
        get(k)
    assert calls == []
    get("b")
    assert calls == ["b"] and d.held == 3000


def test_a_figure_larger_than_the_bound_is_drawn_and_not_kept():
    d = Drawn(max_bytes=500)
    get, calls = _counting(d, 1000)
    get("big")
    get("big")
    assert calls == ["big", "big"] and d.held == 0
