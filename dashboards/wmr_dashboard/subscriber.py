"""The live loop: a Zenoh peer session feeding the batcher, drained into Rerun every few ms.

Samples reach Python through a Zenoh ring channel (`RING_CAPACITY`), not a callback: a Python
callback runs on Zenoh's receive thread and needs the GIL, so a dashboard busy logging held
that thread, its TCP link filled, and the robots' publishers waited on it (a `Block` put waits
up to 5 s, then Zenoh closes the link: the demo's recording once lost the last 10 s of a run
so). With the channel, Zenoh's thread never waits on Python; a dashboard that falls hopelessly
behind loses the oldest samples in the ring, which the sequence tracker reports as never
arrived. One puller thread per subscriber takes samples off the ring, timestamps and queues
them (`Inbox.push`); this module's loop
decodes and logs in batches, sends the blueprint when a robot appears, notes the liveliness
changes of the controller and the planner as events, and stops on SIGINT/SIGTERM, after
`duration_s`, or when the robots have been silent for `idle_exit_s` after sending something.
"Silent" means no sensor samples or plant truth: the controller keeps publishing its status
while in safe-stop, which is a heartbeat, not robot activity.

Runs: several runs on one robot (the demo runs each controller in turn, every run's plant
clock starting at 0) must not share a series. With `runs_stdin` the dashboard reads lines
`run NAME` on stdin (`wmr-demo --dashboard` writes one before each run) and logs what follows
under `/<r>/<NAME>/…`, answering `run NAME` on stdout once every sample received before the
line is logged; with `split_runs` each new controller (its liveliness token appearing) starts
run `run-<n>`. Markers and samples share one queue (`Inbox.push_marker`), so the switch falls
between the samples that arrived before and after it. A `run NAME` line waits, too, until no
sample has arrived for `QUIET_S` (0.3 s): the previous run's last samples can still be on their
way (Zenoh delivers the plant's and the controller's over different links, and the callback
lags behind a busy logging thread), and whatever arrives until then is the previous run's,
since the demo starts the next run only on the answer. On SIGINT/SIGTERM the dashboard likewise
waits until quiet (at most `STOP_WAIT_S`) before it closes its session.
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
QUIET_S = 0.3  # no sample for this long [s]: a run's samples have all arrived
RING_CAPACITY = 1 << 18  # samples buffered between Zenoh and the puller threads (~8 s of a lockstep run)
STOP_WAIT_S = 5.0  # at most this long [s] waiting for quiet when stopping
# Connect / reconnect retry of the default config [ms].
RECONNECT = {"period_init_ms": 10, "period_max_ms": 50, "period_increase_factor": 1.5}


def zenoh_config(connect: list[str] | None, config_file: Path | None) -> zenoh.Config:
    """Peer mode, multicast scouting off, connected to `connect` (default: the controller's
    loopback endpoint, retried every 10-50 ms while it is down); a `config_file` (any Zenoh JSON5 config) replaces those defaults,
    and explicit `connect` endpoints still override its own."""
    if config_file is not None:
        conf = zenoh.Config.from_file(str(config_file))
    else:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
        # Reconnect fast (Zenoh's default backs off to 4 s): the demo restarts the controller
        # for each run, and the dashboard must be back before the run's first samples.
        conf.insert_json5("connect/retry", json.dumps(RECONNECT))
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
    runs: list[str] | None = None  # run names known up front (one blueprint column each)
    runs_stdin: bool = False  # read `run NAME` lines on stdin
    split_runs: bool = False  # a new controller liveliness token starts run `run-<n>`


class LiveDashboard:
    """Subscribes to wmr-slip robots and logs them to a Rerun recording stream."""

    def __init__(self, rec: rr.RecordingStream, opts: Options) -> None:
        self.rec, self.opts = rec, opts
        self.inbox = Inbox()
        self.loggers: dict[tuple[str, str | None], RobotLogger] = {}  # (robot, run) -> logger
        self.run_name: str | None = None  # the current run (None: no runs, `/<r>/…`)
        self.runs: list[str] = list(opts.runs or [])
        self._auto_runs = 0
        self._stop = threading.Event()
        self._last_rx = 0.0

    def stop(self, *_args) -> None:
        self._stop.set()

    # Zenoh and puller threads -----------------------------------------------------------
    def _pull(self, sub) -> None:
        """Takes samples off a subscriber's ring channel until it is undeclared (a thread)."""
        try:
            for sample in sub:
                self._on_sample(sample)
        except Exception as e:  # the channel closed under us: the session is closing
            print(f"wmr-dashboard: subscriber ended: {e}", file=sys.stderr, flush=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        now = time.monotonic_ns()
        if key.endswith("/sensors") or key.endswith("/truth"):
            self._last_rx = now / 1e9
        self.inbox.push(now, key, sample.payload.to_bytes())

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        self.inbox.push_marker(time.monotonic_ns(),
                               ("alive", str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    def _read_stdin(self) -> None:
        """`run NAME` lines -> run markers (a thread; ends at EOF)."""
        for line in sys.stdin:
            words = line.split()
            if len(words) == 2 and words[0] == "run":
                self.inbox.push_marker(time.monotonic_ns(), ("run", words[1]))
            elif words:
                print(f"wmr-dashboard: ignored stdin line {line.strip()!r} (expected `run NAME`)",
                      file=sys.stderr, flush=True)

    # Logging thread ---------------------------------------------------------------------
    def _blueprint(self) -> None:
        robots = sorted({r for r, _ in self.loggers} | set(self.opts.robots or []))
        self.rec.send_blueprint(dashboard_blueprint(robots, self.runs), make_active=True)

    def _logger(self, robot: str) -> RobotLogger:
        key = (robot, self.run_name)
        lg = self.loggers.get(key)
        if lg is None:
            lg = self.loggers[key] = RobotLogger(self.rec, robot, run=self.run_name)
            self._blueprint()
            run = f" run {self.run_name}" if self.run_name else ""
            print(f"wmr-dashboard: watching robot {robot}{run}", file=sys.stderr, flush=True)
        return lg

    def _start_run(self, name: str) -> None:
        self.run_name = name
        if name not in self.runs:
            self.runs.append(name)
            self._blueprint()

    def _marker(self, marker: tuple) -> None:
        if marker[0] == "run":
            self._start_run(marker[1])
            print(f"run {marker[1]}", flush=True)
            return
        _, key, alive = marker
        split = keys.split(key)
        if not split:
            return
        who = split[1].split("/")[1]  # alive/controller/<id>, alive/planner
        if alive and who == "controller" and self.opts.split_runs:
            if self._auto_runs == 0 or any(lg.counts for (r, _), lg in self.loggers.items()
                                           if r == split[0]):
                self._auto_runs += 1
                self._start_run(f"run-{self._auto_runs}")
        lg = self._logger(split[0])
        lg.event(lg.last_t_ns, f"{who} {'alive' if alive else 'gone'} ({key})",
                 "INFO" if alive else "WARN")

    def _quiet(self) -> bool:
        return time.monotonic_ns() - self.inbox.last_push_ns >= QUIET_S * 1e9

    def _drain_into_current(self) -> int:
        n = 0
        for robot, batch in self.inbox.drain().items():
            n += 1
            self._logger(robot).log(batch)
        return n

    def _pump(self) -> int:
        n = 0
        while True:
            n += self._drain_into_current()
            marker = self.inbox.peek_marker()
            if marker is None:
                return n
            if marker[0] == "run":
                if not self._quiet():
                    return n  # the previous run's last samples may still come: next time
                self.inbox.take_marker()
                # Everything queued behind the line arrived before quiet: the previous run's.
                later_runs = []
                while True:
                    n += self._drain_into_current()
                    m = self.inbox.take_marker()
                    if m is None:
                        break
                    if m[0] == "run":
                        later_runs.append(m)
                    else:
                        self._marker(m)
                for m in [marker, *later_runs]:
                    self._marker(m)
                continue
            self._marker(self.inbox.take_marker())

    def run(self) -> dict:
        """Runs until stopped; returns a summary: per robot, samples per series, rejected
        payloads, per stream the seqs that never arrived, and the controller's count of
        repeated sensor samples (`sensor_duplicate` of its newest status). A named run's
        robot appears as `<robot>/<run>`."""
        subs_keys = [keys.subscription(r) for r in (self.opts.robots or [None])]
        live_keys = [keys.liveliness(r) for r in (self.opts.robots or [None])]
        conf = zenoh_config(self.opts.connect, self.opts.zenoh_config)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self.stop)
        session = zenoh.open(conf)
        try:
            data_subs = [session.declare_subscriber(k, zenoh.handlers.RingChannel(RING_CAPACITY))
                         for k in subs_keys]
            pullers = [threading.Thread(target=self._pull, args=(s,), daemon=True)
                       for s in data_subs]
            for t in pullers:
                t.start()
            # Liveliness changes are rare: a callback is fine there.
            subs = data_subs + [
                session.liveliness().declare_subscriber(k, self._on_liveliness, history=True)
                for k in live_keys]
            if self.opts.robots:
                self._blueprint()
            if self.opts.runs_stdin:
                threading.Thread(target=self._read_stdin, daemon=True).start()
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
            # Samples of the last steps may still be on their way: wait until quiet.
            end = time.monotonic() + STOP_WAIT_S
            while not self._quiet() and time.monotonic() < end:
                self._pump()
                time.sleep(0.02)
            for s in subs:
                s.undeclare()
            for t in pullers:
                t.join(timeout=2.0)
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
                for r, lg in sorted(((lg.root.strip("/"), lg) for lg in self.loggers.values()))
            },
        }
