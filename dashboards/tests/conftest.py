"""Shared paths for the dashboard tests."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo() -> Path:
    """The wmr-slip repository root."""
    return REPO


def _record_offline(path: Path, payloads, every: int, arrival_ns=lambda i: i):
    """Logs `(key, payload)` pairs as the live dashboard would — queued in an `Inbox`, drained
    into a `RobotLogger` for robot r1 every `every` samples, so batch edges fall inside steps —
    into a real `.rrd` at `path`; returns the recording read back and the logger."""
    from wmr_dashboard import batcher, blueprint, recording, rerun_log, viewer

    rec = viewer.open_recording(save=path, blueprint=blueprint.dashboard_blueprint(["r1"]))
    inbox, lg = batcher.Inbox(), rerun_log.RobotLogger(rec, "r1")
    for i, (key, payload) in enumerate(payloads):
        inbox.push(arrival_ns(i), key, payload)
        if i % every == 0:
            for b in inbox.drain().values():
                lg.log(b)
    for b in inbox.drain().values():
        lg.log(b)
    rec.flush()
    rec.disconnect()
    return recording.read(path), lg


@pytest.fixture(scope="session")
def record_offline():
    """`record_offline(path, payloads, every, arrival_ns=…) -> (recording, logger)`."""
    return _record_offline
