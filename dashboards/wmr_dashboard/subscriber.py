"""The live loop: a Zenoh peer session feeding the batcher, drained into Rerun every few ms.

Zenoh's thread only timestamps and queues each sample (`Inbox.push`); this module's loop
decodes and logs in batches, sends the blueprint when a robot appears, notes the liveliness
changes of the controller and the planner as events, and stops on SIGINT/SIGTERM, after
`duration_s`, or when the robots have been silent for `idle_exit_s` after sending something.
"Silent" means no sensor samples or plant truth: the controller keeps publishing its status
while in safe-stop, which is a heartbeat, not robot activity.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import rerun as rr
import zenoh

from . import keys
from .batcher import Inbox
from .blueprint import dashboard_blueprint
from .rerun_log import RobotLogger

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"


def zenoh_config(connect: list[str] | None, config_file: Path | None) -> zenoh.Config:
    """Peer mode, multicast scouting off, connected to `connect` (default: the controller's
    loopback endpoint); a `config_file` (any Zenoh JSON5 config) replaces those defaults,
    and explicit `connect` endpoints still override its own."""
    if config_file is not None:
        conf = zenoh.Config.from_file(str(config_file))
    else:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
        connect = connect or [DEFAULT_CONNECT]
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    return conf


@dataclass
class Options:
    """What the live dashboard watches and when it stops."""

    robots: list[str] | None = None  # None: every robot (`wmr/**`)
    connect: list[str] | None = None
    zenoh_config: Path | None = None
    flush_s: float = 0.05
    duration_s: float | None = None
    idle_exit_s: float | None = None


class LiveDashboard:
    """Subscribes to wmr-slip robots and logs them to a Rerun recording stream."""

    def __init__(self, rec: rr.RecordingStream, opts: Options) -> None:
        self.rec, self.opts = rec, opts
        self.inbox = Inbox()
        self.loggers: dict[str, RobotLogger] = {}
        self._liveliness: list[tuple[str, bool]] = []
        self._stop = threading.Event()
        self._last_rx = 0.0

    def stop(self, *_args) -> None:
        self._stop.set()

    # Zenoh threads ----------------------------------------------------------------------
    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        now = time.monotonic_ns()
        if key.endswith("/sensors") or key.endswith("/truth"):
            self._last_rx = now / 1e9
        self.inbox.push(now, key, sample.payload.to_bytes())

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        self._liveliness.append((str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    # Logging thread ---------------------------------------------------------------------
    def _logger(self, robot: str) -> RobotLogger:
        lg = self.loggers.get(robot)
        if lg is None:
            lg = self.loggers[robot] = RobotLogger(self.rec, robot)
            self.rec.send_blueprint(dashboard_blueprint(self.loggers), make_active=True)
            print(f"wmr-dashboard: watching robot {robot}", file=sys.stderr, flush=True)
        return lg

    def _pump(self) -> int:
        n = len(self.inbox)
        for robot, batch in self.inbox.drain(n).items():
            self._logger(robot).log(batch)
        while self._liveliness:
            key, alive = self._liveliness.pop(0)
            split = keys.split(key)
            if split:
                lg = self._logger(split[0])
                who = split[1].split("/")[1]  # alive/controller/<id>, alive/planner
                lg.event(lg.last_t_ns, f"{who} {'alive' if alive else 'gone'} ({key})",
                         "INFO" if alive else "WARN")
        return n

    def run(self) -> dict:
        """Runs until stopped; returns a summary: per robot, samples per series, rejected
        payloads, per stream the seqs that never arrived, and the controller's count of
        repeated sensor samples (`sensor_duplicate` of its newest status)."""
        subs_keys = [keys.subscription(r) for r in (self.opts.robots or [None])]
        live_keys = [keys.liveliness(r) for r in (self.opts.robots or [None])]
        conf = zenoh_config(self.opts.connect, self.opts.zenoh_config)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self.stop)
        session = zenoh.open(conf)
        try:
            subs = [session.declare_subscriber(k, self._on_sample) for k in subs_keys]
            subs += [session.liveliness().declare_subscriber(k, self._on_liveliness, history=True)
                     for k in live_keys]
            if self.opts.robots:
                self.rec.send_blueprint(dashboard_blueprint(self.opts.robots), make_active=True)
            print(f"wmr-dashboard: ready, subscribed to {', '.join(subs_keys)}",
                  file=sys.stderr, flush=True)
            start = time.monotonic()
            while not self._stop.is_set():
                self._pump()
                now = time.monotonic()
                if self.opts.duration_s is not None and now - start >= self.opts.duration_s:
                    break
                if (self.opts.idle_exit_s is not None and self._last_rx
                        and now - self._last_rx >= self.opts.idle_exit_s):
                    break
                self._stop.wait(self.opts.flush_s)
            for s in subs:
                s.undeclare()
        finally:
            session.close()
        self._pump()
        self.rec.flush()
        return self.summary()

    def summary(self) -> dict:
        return {
            "received": self.inbox.received,
            "robots": {
                r: {"series": dict(lg.counts), "rejected": dict(lg.rejected),
                    "lost": lg.seqs.lost(), "sensor_duplicate": lg.sensor_duplicate}
                for r, lg in sorted(self.loggers.items())
            },
        }
