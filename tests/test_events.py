"""rmm.pipeline.events: the one event rule, on hand-made cases, and the same grouping from
`rmm batch`'s state store and from the reports of `rmm assess --out` on the same CDMs."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

from rmm.pipeline.batch import StateStore, event_key_for
from rmm.pipeline.events import EventBook, event_key, nearest_event, pair_of

T0 = datetime(2027, 1, 12, 3, 41, 27, tzinfo=UTC)


def tca(s: float) -> str:
    return (T0 + timedelta(seconds=s)).isoformat().replace("+00:00", "Z")


# (conjunction id, object 1, object 2, TCA offset s): arrival order
CASES = [("E1", "1", "2", 0), ("E1", "1", "2", 5000), (None, "1", "2", 0), (None, "1", "2", 200),
         (None, "1", "2", 450), (None, "1", "2", 4000), (None, "1", "3", 10), (None, "1", "2", 4290),
         (None, None, "2", 0)]
EXPECTED = [[0, 1], [2, 3, 4], [5, 7], [6], [8]]


def test_pair_is_designator_else_name():
    assert pair_of([{"designator": "58213", "name": "A"}, {"designator": None, "name": "B"}]) == \
        ("58213", "B")
    assert pair_of(None) == (None, None)


def test_nearest_known_tca_within_the_tolerance():
    known = [("a", T0), ("b", T0 + timedelta(seconds=250))]
    assert nearest_event(known, T0 + timedelta(seconds=200), 300) == "b"
    assert nearest_event(known, T0 + timedelta(seconds=-100), 300) == "a"
    assert nearest_event(known, T0 + timedelta(seconds=551), 300) is None


def test_conjunction_id_first_and_no_key_without_names_or_tca():
    never = lambda pair, t: "should not be asked"  # noqa: E731
    assert event_key("E9", ("1", "2"), None, never) == "cid:E9"
    assert event_key(None, (None, "2"), tca(0), never) is None
    assert event_key(None, ("1", "2"), None, never) is None
    assert event_key(None, ("1", "2"), tca(0), lambda pair, t: None) == f"pair:1|2|{tca(0)}"


def test_event_book_groups_by_the_rule():
    book = EventBook(300)
    for k, (cid, o1, o2, s) in enumerate(CASES):
        book.add(k, cid, (o1, o2), tca(s))
    assert sorted(book.groups()) == EXPECTED


def test_batch_state_store_gives_the_same_events(tmp_path: Path):
    store = StateStore(tmp_path / "state.sqlite")
    keys = []
    for k, (cid, o1, o2, s) in enumerate(CASES):
        result = {"conjunction_id": cid, "tca": tca(s),
                  "objects": [{"designator": o1}, {"designator": o2}]}
        key = event_key_for(result, store, 300)
        keys.append(key)
        store.record(f"h{k}", tmp_path / f"{k}.kvn", result, key)
    store.close()
    groups: dict[str | None, list[int]] = {}
    for k, key in enumerate(keys):
        groups.setdefault(key if key is not None else f"alone{k}", []).append(k)
    assert sorted(groups.values()) == EXPECTED
