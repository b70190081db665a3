"""The store's count of the requests a client address holds at once (migration 0011), on both stores: a
client's places up to its cap, taken atomically by every API worker process, under a lease that the
holder renews and that frees a crashed holder's places."""

from tests.db.racing import race_two_engines

T0 = 1_800_000_000.0


def test_a_client_holds_at_most_its_cap_and_a_place_given_back_is_taken_again(store):
    holds = store.client_holds
    taken = [holds.take("203.0.113.5", cap=3, holder="a", lease=30, now=T0) for _ in range(4)]
    assert taken == [0, 1, 2, None]
    assert holds.take("203.0.113.6", cap=3, holder="a", lease=30, now=T0) == 0  # another address: its own places
    holds.release("203.0.113.5", 1, holder="a")
    assert holds.held("203.0.113.5", now=T0) == 2
    assert holds.take("203.0.113.5", cap=3, holder="b", lease=30, now=T0) == 1
    holds.release("203.0.113.5", 1, holder="a")  # not a's any more: b's place is untouched
    assert holds.held("203.0.113.5", now=T0) == 3


def test_a_crashed_holders_places_are_free_once_their_lease_ends_and_a_live_one_renews_its_own(store):
    holds = store.client_holds
    assert [holds.take("c", cap=2, holder="crashed", lease=30, now=T0) for _ in range(2)] == [0, 1]
    assert holds.take("c", cap=2, holder="live", lease=30, now=T0 + 29) is None
    assert holds.take("c", cap=2, holder="live", lease=30, now=T0 + 31) == 0  # the crashed holder's lease ran out
    assert holds.renew("live", lease=30, now=T0 + 55) == 1  # renewed: held till T0 + 85; slot 1 (expired) dropped
    assert holds.take("c", cap=2, holder="other", lease=30, now=T0 + 80) == 1
    assert holds.take("c", cap=2, holder="other", lease=30, now=T0 + 80) is None
    holds.release_all("other")
    assert holds.held("c", now=T0 + 80) == 1


def test_two_processes_taking_at_once_get_exactly_the_cap(db_url):
    """Two engines (as two worker processes have) and eight threads race for 4 places of one address."""
    taken = race_two_engines(db_url, lambda store, k: store.client_holds.take("203.0.113.5", cap=4, holder=f"p{k % 2}",
                                                                               lease=60), calls=3)
    assert len(taken) == 24 and sorted(s for s in taken if s is not None) == [0, 1, 2, 3]
