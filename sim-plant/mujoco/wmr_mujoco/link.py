"""The plant's Zenoh side, exactly what a real base declares (as `sim-plant/node/src/link.rs`).

The session: peer mode, multicast scouting off, quick reconnects, a 16-slot real-time queue,
listening on an ephemeral loopback port and connecting to the controller's well-known one
(`wmr_link::zenoh_config`, role client); `--zenoh-config` replaces all of that, explicit
endpoints override it. Publishes `sensors` and `truth` (real-time priority, express, dropped
when congested); subscribes to `torque`, and in Zenoh's callback
checks the key (the robot's own, not a wildcard put) and the sender (the id attached must be that
of the controller the plant is bound to: its liveliness token `wmr/<robot>/alive/controller/<id>`,
as `sim-plant/node/src/binding.rs`), decodes and validates each command (a failure is counted and
dropped), stamps its arrival and queues it.
"""

from __future__ import annotations

import json
import queue
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh
from wmr_dashboard import codec, errors, keys
from wmr_dashboard.messages import PlantTruth, SensorSample, TorqueCommand

from .wire import check_command

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


def zenoh_config(connect: list[str], listen: list[str], config_file: Path | None) -> zenoh.Config:
    """The session configuration of `wmr_link::zenoh_config` for a client (the plant)."""
    if config_file is not None:
        conf = zenoh.Config.from_file(str(config_file))
    else:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("connect/retry",
                          "{ period_init_ms: 50, period_max_ms: 250, period_increase_factor: 2 }")
        conf.insert_json5("connect/timeout_ms", "500")
        conf.insert_json5("transport/link/tx/queue/size/real_time", "16")
        conf.insert_json5("transport/shared_memory/enabled", "false")
        conf.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
        conf.insert_json5("connect/endpoints", json.dumps([DEFAULT_ENDPOINT]))
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    return conf


@dataclass(frozen=True)
class Arrival:
    """A decoded, validated torque command and when its callback ran (`perf_counter`)."""

    cmd: TorqueCommand
    at: float


def _publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    return session.declare_publisher(key, priority=zenoh.Priority.REAL_TIME, express=True,
                                     congestion_control=zenoh.CongestionControl.DROP)


class PlantLink:
    """The plant's endpoints for one robot."""

    def __init__(self, session: zenoh.Session, robot: str, truth: bool) -> None:
        self.session, self.robot = session, robot
        self.torques: queue.SimpleQueue[Arrival] = queue.SimpleQueue()
        self.rejected = 0
        self.foreign = 0
        self._torque_key = f"wmr/{robot}/torque"
        self._alive_prefix = f"wmr/{robot}/alive/controller/"
        self._live: set[str] = set()
        self.bound: str | None = None
        self._tokens = session.liveliness().declare_subscriber(
            self._alive_prefix + "*", self._on_token, history=True)
        self._sub = session.declare_subscriber(self._torque_key, self._on_torque)
        self._sensors = _publisher(session, f"wmr/{robot}/sensors")
        self._truth = _publisher(session, f"wmr/{robot}/truth") if truth else None

    def _bind(self, cid: str, alive: bool) -> None:
        if alive:
            self._live.add(cid)
            if self.bound is None:
                self.bound = cid
        else:
            self._live.discard(cid)
            if self.bound == cid:
                self.bound = min(self._live) if self._live else None

    def _on_token(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if key.startswith(self._alive_prefix) and "/" not in key[len(self._alive_prefix):]:
            self._bind(key[len(self._alive_prefix):], sample.kind == zenoh.SampleKind.PUT)

    def _on_torque(self, sample: zenoh.Sample) -> None:
        at = time.perf_counter()
        att = sample.attachment
        sender = att.to_bytes().decode("utf-8", "replace") if att is not None else None
        if str(sample.key_expr) != self._torque_key or self.bound is None or sender != self.bound:
            self.foreign += 1
            if self.foreign <= 10 or self.foreign % 1000 == 0:
                print(f"wmr-mujoco-plant: torque command ignored ({self.foreign}): not from the "
                      f"bound controller {self.bound} on {self._torque_key}", file=sys.stderr)
            return
        try:
            cmd = codec.decode(sample.payload.to_bytes(), TorqueCommand)
            why = check_command(cmd)  # type: ignore[arg-type]
        except errors.DecodeError as e:
            why = str(e)
        if why is None:
            self.torques.put(Arrival(cmd, at))  # type: ignore[arg-type]
            return
        self.rejected += 1
        if self.rejected <= 10 or self.rejected % 1000 == 0:
            print(f"wmr-mujoco-plant: torque command rejected ({self.rejected}): {why}",
                  file=sys.stderr)

    def publish_step(self, s: SensorSample, t: PlantTruth) -> float:
        """Publishes a period's sample, then its truth; returns when the sample's put began."""
        sent = self.publish_sample(s)
        if self._truth is not None:
            self._truth.put(codec.encode(t))
        return sent

    def publish_sample(self, s: SensorSample) -> float:
        """Publishes (or re-publishes) a sample; returns when its put began."""
        payload = codec.encode(s)
        sent = time.perf_counter()
        self._sensors.put(payload)
        return sent

    def wait_for_controller(self, timeout_s: float) -> dict | None:
        """Waits for the controller's liveliness token, then asks its `config` queryable;
        returns the configuration it replied (JSON), or None if none appeared in time."""
        deadline = time.monotonic() + timeout_s
        alive = self._alive_prefix + "*"
        while time.monotonic() < deadline:
            for r in self.session.liveliness().get(alive, timeout=0.5):
                if r.ok is not None:
                    key = str(r.ok.key_expr)
                    self._bind(key[len(self._alive_prefix):], True)
            if self.bound is not None:
                for r in self.session.get(f"wmr/{self.robot}/config", timeout=2.0):
                    if r.ok is not None:
                        return json.loads(r.ok.payload.to_string())
            time.sleep(0.05)
        return None

    def close(self) -> None:
        """Undeclares the endpoints."""
        self._sub.undeclare()
        self._tokens.undeclare()
        self._sensors.undeclare()
        if self._truth is not None:
            self._truth.undeclare()
