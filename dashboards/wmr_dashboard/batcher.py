"""Raw Zenoh samples -> decoded messages grouped per robot and kind, taken out in batches.

The Zenoh callback only appends `(arrival_ns, key, payload)` to a deque (thread-safe, no
decoding on Zenoh's thread); the logging thread calls `drain()` and gets one `Batch` per
robot with every message decoded, and the payloads that failed to decode counted by error.

A *marker* (`push_marker`: the start of a named run, from the demo on the dashboard's stdin,
or a controller's liveliness change) sits in the same queue as the samples, so what arrived
before it is drained, and logged, before it: `drain()` stops at a marker and `take_marker()`
then pops it.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field

from . import codec, errors, keys
from .messages import Message

# Which message kind belongs on which key leaf.
LEAF_KIND = {
    "sensors": "SensorSample",
    "reference": "ReferenceSample",
    "torque": "TorqueCommand",
    "wheel_speed": "WheelSpeedCommand",
    "slip": "SlipEstimate",
    "status": "ControllerStatus",
    "truth": "PlantTruth",
}


@dataclass
class Batch:
    """Everything one robot sent since the last drain."""

    robot: str
    # kind name -> [(arrival_ns at the dashboard, message)], in arrival order.
    messages: dict[str, list[tuple[int, Message]]] = field(
        default_factory=lambda: collections.defaultdict(list)
    )
    # error class name -> count, for payloads that did not decode.
    rejected: collections.Counter = field(default_factory=collections.Counter)

    def of(self, kind: str) -> list[tuple[int, Message]]:
        """Messages of one kind (empty list if none)."""
        return self.messages.get(kind, [])


class Inbox:
    """Thread-safe queue of raw samples; `drain()` decodes and groups them."""

    def __init__(self) -> None:
        self._raw: collections.deque[tuple[int, str, bytes]] = collections.deque()
        self.received = 0
        self.last_push_ns = 0  # arrival_ns of the newest sample pushed

    def push(self, arrival_ns: int, key: str, payload: bytes) -> None:
        """Called from the Zenoh thread: O(1), no decoding."""
        self._raw.append((arrival_ns, key, payload))
        self.last_push_ns = arrival_ns

    def push_marker(self, arrival_ns: int, marker: object) -> None:
        """Queues a marker (any object but bytes) behind every sample received so far."""
        self._raw.append((arrival_ns, "", marker))

    def peek_marker(self) -> object | None:
        """The marker at the head of the queue (left there), or None."""
        if self._raw and self._raw[0][1] == "" and not isinstance(self._raw[0][2], bytes):
            return self._raw[0][2]
        return None

    def take_marker(self) -> object | None:
        """The marker at the head of the queue (popped), or None if the head is a sample."""
        if self._raw and self._raw[0][1] == "" and not isinstance(self._raw[0][2], bytes):
            return self._raw.popleft()[2]
        return None

    def __len__(self) -> int:
        return len(self._raw)

    def drain(self, limit: int | None = None) -> dict[str, Batch]:
        """Decodes up to `limit` queued samples (all by default) into one batch per robot,
        stopping before the first marker."""
        batches: dict[str, Batch] = {}
        n = len(self._raw) if limit is None else min(limit, len(self._raw))
        for _ in range(n):
            if self._raw[0][1] == "" and not isinstance(self._raw[0][2], bytes):
                break  # a marker: the caller takes it, then drains on
            arrival_ns, key, payload = self._raw.popleft()
            split = keys.split(key)
            if split is None or split[1] not in LEAF_KIND:
                continue  # config replies, liveliness, foreign keys
            robot, leaf = split
            batch = batches.get(robot) or batches.setdefault(robot, Batch(robot))
            try:
                msg = codec.decode(payload)
            except errors.DecodeError as e:
                batch.rejected[type(e).__name__] += 1
                continue
            if type(msg).__name__ != LEAF_KIND[leaf]:
                batch.rejected["WrongKind"] += 1
                continue
            batch.messages[type(msg).__name__].append((arrival_ns, msg))
            self.received += 1
        return batches
