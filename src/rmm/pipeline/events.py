"""Which CDMs are one event: the one rule, for `rmm batch` (its state store keeps the events
across runs) and for the reports of `rmm assess --out` (the CDMs given together) alike.

The rule, taking the CDMs in the order they come (the inbox scan in batch, the command line in
assess):
  1. CDMs with the same CONJUNCTION_ID are one event, whatever their TCAs;
  2. without one, a CDM joins the event of CDMs without one of the same object pair (each object
     named by its OBJECT_DESIGNATOR, else its OBJECT_NAME) that already holds a CDM whose TCA is
     within the tolerance (`batch.event_tca_tolerance_s`, 300 s) of its own; of several, the
     one with the nearest TCA;
  3. else it starts an event of its own (key `pair:O1|O2|TCA`). A CDM without both object names
     or without a TCA belongs to no event.

Why: CONJUNCTION_ID is the originator's own grouping, and an originator that sends it knows
better than any TCA test: a guess by TCA never adds a CDM to an event the originator named.
Without it, successive CDMs of one encounter move its TCA by seconds, rarely minutes, as
tracking improves; matching against every TCA already in the event follows
that drift, while the next encounter of the same pair, at least an orbit (~90 min) away, stays
apart. The nearest TCA decides when two events qualify, so a CDM never joins an event farther
away than one that is closer.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from datetime import datetime
from typing import Any

from rmm.fmt import parse_iso

Pair = tuple[str | None, str | None]


def pair_of(objects: list[dict[str, Any]] | None) -> Pair:
    """The names that identify objects 1 and 2 of a result: designator, else name."""
    objects = objects or [{}, {}]
    o1, o2 = ((o.get("designator") or o.get("name")) for o in (list(objects) + [{}, {}])[:2])
    return o1, o2


def nearest_event(known: Iterable[tuple[str, datetime]], tca: datetime,
                  tolerance_s: float) -> str | None:
    """The key of the known (key, TCA) nearest to `tca` within the tolerance, else None."""
    best = None
    for key, tca_known in known:
        gap = abs((tca_known - tca).total_seconds())
        if gap <= tolerance_s and (best is None or gap < best[0]):
            best = (gap, key)
    return best[1] if best else None


def is_pair_event(key: str) -> bool:
    """Whether an event key was made by rule 2/3 (the events rule 2 may join)."""
    return key.startswith("pair:")


def event_key(conjunction_id: str | None, pair: Pair, tca_text: str | None,
              find: Callable[[Pair, datetime], str | None]) -> str | None:
    """The event key of one CDM by the module's rule; `find(pair, tca)` looks for a known event
    of the pair (rule 2: `nearest_event` over the pair's known TCAs)."""
    if conjunction_id:
        return f"cid:{conjunction_id}"
    o1, o2 = pair
    if not (o1 and o2 and tca_text):
        return None
    return find(pair, parse_iso(tca_text)) or f"pair:{o1}|{o2}|{tca_text}"


class EventBook:
    """The rule over CDMs held in memory (`rmm assess --out`): `add` them in order, `groups()`
    gives the events (lists of what was added), each CDM without an event alone."""

    def __init__(self, tolerance_s: float):
        self.tolerance_s = float(tolerance_s)
        self._known: dict[Pair, list[tuple[str, datetime]]] = {}
        self._groups: dict[str, list[Any]] = {}
        self._alone: list[list[Any]] = []

    def _find(self, pair: Pair, tca: datetime) -> str | None:
        return nearest_event(self._known.get(pair, ()), tca, self.tolerance_s)

    def add(self, item: Any, conjunction_id: str | None, pair: Pair, tca_text: str | None) -> None:
        key = event_key(conjunction_id, pair, tca_text, self._find)
        if key is None:
            self._alone.append([item])
            return
        self._groups.setdefault(key, []).append(item)
        if tca_text and not conjunction_id:
            self._known.setdefault(pair, []).append((key, parse_iso(tca_text)))

    def groups(self) -> list[list[Any]]:
        return list(self._groups.values()) + self._alone
