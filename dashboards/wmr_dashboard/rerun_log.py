"""Decoded message batches -> Rerun entities on the `sim_time` timeline.

Entity layout, per robot `<r>` (all times are the plant's sample time `t_ns`); a named run
(`RobotLogger(run=NAME)`: the demo's controllers, one after another on one robot, each run's
clock starting at 0) has the same layout under `/<r>/<NAME>/`, so no series holds two runs:

| entity                                  | archetype      | from                          |
|-----------------------------------------|----------------|-------------------------------|
| `/<r>/floor/map/reference`, `/actual`       | LineStrips2D   | reference / truth (or sensors)|
| `/<r>/floor/map/measured`               | LineStrips2D   | sensors (what the controller sees) |
| `/<r>/floor/map/robot`, `/<r>/floor/map/heading`| Points2D, Arrows2D per sample | truth (or sensors) |
| `/<r>/errors/{x_e,y_e,theta_e}`         | Scalars        | truth vs reference, per sample|
| `/<r>/torque/{tau_l,tau_r}`             | Scalars        | TorqueCommand of kind Answer (one per step) |
| `/<r>/torque/{stop_watchdog,stop_shutdown,refused}` | Scalars, points | TorqueCommand of kind WatchdogStop / ShutdownStop / Refused (zero torque) |
| `/<r>/wheel_speed/{omega_d_l,omega_d_r}`, `/<r>/wheel_speed/stop` | Scalars, points | WheelSpeedCommand (output mode `velocity`): set-points of kind Answer; stops (zero wheel speed) as markers; caps as events |
| `/<r>/slip/{i_l,i_r}` true, `{i_hat_l,i_hat_r}` estimated | Scalars | PlantTruth, SlipEstimate (longitudinal slip ratio [1]) |
| `/<r>/lateral/{v_lat,v_lat_hat}`        | Scalars        | PlantTruth, SlipEstimate (lateral side-slip speed [m/s]) |
| `/<r>/friction/{mu_l,mu_r}`, `/<r>/floor/map/friction` | Scalars, Points2D | PlantTruth (μ under each wheel; the path shaded by μ, when the plant models it) |
| `/<r>/speed/{v,v_r}`, `/<r>/turn/{w,w_r}`| Scalars       | truth, reference              |
| `/<r>/fwnn/{u_hat_l,u_hat_r}`           | Scalars        | ControllerStatus              |
| `/<r>/status/{x_e,y_e,theta_e,s_l,s_r}` | Scalars        | ControllerStatus (controller's view) |
| `/<r>/loop/round_trip_us`               | Scalars        | sensor -> torque (or wheel-speed command), as seen here [µs] |
| `/<r>/loop/compute_us`                  | Scalars        | ControllerStatus.compute_ns [µs] |
| `/<r>/events`                           | TextLog        | mode changes, stops (watchdog vs commanded), refusals, traction-limited wheels, repeated samples, liveliness, rejected payloads, lost samples |

Scalar series are sent column-wise (`send_columns`), one call per series per batch.

Tracking errors pair a truth sample with the reference of the same `seq` (the plant's step
index; the planner's grid index, the same step on our simulator), as the evaluator of the run
(`wmr_loop::remote::evaluate_trace`) judges the plant's trace against the planner's path;
whatever arrives first waits for the other.

A torque command's `kind` (protocol version 3) says what it is. Only an `Answer` is the
control torque of a step and goes to `tau_l`/`tau_r`. When the lockstep plant re-sends a
step's sample (its answer was late), the controller answers the repeat with the same
`Answer`, byte for byte: an `Answer` with the `seq` and `t_ns` of the previous `Answer` is
that repeat and is not plotted again; the controller counts these in the status's
`sensor_duplicate`, which the dashboard reports. The stop kinds (zero torque) are markers in
the torque panel, each with an event: `torque/stop_watchdog` (the sensor watchdog fired; the
`t_ns` is the last accepted sample's), `torque/stop_shutdown` (the controller stopped) and
`torque/refused` (the controller refused that sample). A `WatchdogStop` followed by more
`Answer`s of the same run was the controller's wall-clock watchdog firing while the plant was
merely slow (a lockstep simulator is not a dead base): its event says so, and the stop stays on
its own marker series, never confused with the commanded `ShutdownStop`. The slip estimate's
`TRACTION_LEFT`/`TRACTION_RIGHT` flags (traction control backing a wheel's torque off) give an
event when an episode starts and one when the flag has stayed off for 0.1 s (with the steps
limited), not one per flicker. References come from the planner,
on the plant's grid (`seq` = step) and a horizon ahead of the robot's clock; one it sends
again (its window, re-sent when a controller subscribes again) is logged once.
"""

from __future__ import annotations

import collections

import numpy as np
import rerun as rr

from .batcher import Batch
from .messages import CommandKind, ControllerMode
from .seqs import SeqTracker
from .tracking import tracking_errors

TIMELINE = "sim_time"

# Series name -> (legend, RGB colour). Left wheel blue, right wheel orange; truth darker.
SERIES_STYLE = {
    "errors/x_e": ("x_e [m]", (31, 119, 180)),
    "errors/y_e": ("y_e [m]", (255, 127, 14)),
    "errors/theta_e": ("θ_e [rad]", (44, 160, 44)),
    "torque/tau_l": ("τ_l [N·m]", (31, 119, 180)),
    "torque/tau_r": ("τ_r [N·m]", (255, 127, 14)),
    "torque/stop_watchdog": ("watchdog stop, wall clock (τ = 0)", (214, 39, 40)),
    "torque/stop_shutdown": ("commanded shutdown stop (τ = 0)", (140, 20, 20)),
    "torque/refused": ("sample refused (τ = 0)", (148, 103, 189)),
    "slip/i_l": ("i_l true [1]", (20, 60, 140)),
    "slip/i_r": ("i_r true [1]", (200, 80, 0)),
    "slip/i_hat_l": ("î_l estimated [1]", (120, 180, 240)),
    "slip/i_hat_r": ("î_r estimated [1]", (255, 190, 120)),
    "lateral/v_lat": ("v_lat true [m/s]", (20, 60, 140)),
    "lateral/v_lat_hat": ("v̂_lat estimated [m/s]", (120, 180, 240)),
    "friction/mu_l": ("μ_l [1]", (31, 119, 180)),
    "friction/mu_r": ("μ_r [1]", (255, 127, 14)),
    "speed/v": ("v [m/s]", (31, 119, 180)),
    "speed/v_r": ("v_r [m/s]", (150, 150, 150)),
    "turn/w": ("w [rad/s]", (31, 119, 180)),
    "turn/w_r": ("w_r [rad/s]", (150, 150, 150)),
    "fwnn/u_hat_l": ("û_l [N·m]", (31, 119, 180)),
    "fwnn/u_hat_r": ("û_r [N·m]", (255, 127, 14)),
    "status/x_e": ("x_e (controller) [m]", (31, 119, 180)),
    "status/y_e": ("y_e (controller) [m]", (255, 127, 14)),
    "status/theta_e": ("θ_e (controller) [rad]", (44, 160, 44)),
    "status/s_l": ("s_l [rad/s]", (148, 103, 189)),
    "status/s_r": ("s_r [rad/s]", (140, 86, 75)),
    "wheel_speed/omega_d_l": ("ω_d,l commanded [rad/s]", (31, 119, 180)),
    "wheel_speed/omega_d_r": ("ω_d,r commanded [rad/s]", (255, 127, 14)),
    "wheel_speed/stop": ("stop: zero wheel speed", (214, 39, 40)),
    "loop/round_trip_us": ("sensor→command round trip [µs]", (214, 39, 40)),
    "loop/compute_us": ("controller step [µs]", (148, 103, 189)),
}
REFERENCE_COLOR = (150, 150, 150)
ACTUAL_COLOR = (31, 119, 180)
MEASURED_COLOR = (44, 160, 44)
ROBOT_COLOR = (214, 39, 40)
# The floor under the path, by friction coefficient μ: ice (μ ≤ MU_LOW) to dry (μ ≥ MU_HIGH).
MU_LOW, MU_HIGH = 0.1, 0.8
ICE_COLOR, DRY_COLOR = (60, 160, 255), (85, 85, 85)
# Slip-estimate flag bits (protocol `slip_flags`): traction control limits a wheel.
TRACTION_BITS = {"left": 1 << 3, "right": 1 << 4}
TRACTION_RELEASE_NS = 100_000_000  # flag off this long [ns]: the episode is over
NO_OBSERVER_BIT = 1 << 2  # the active controller has no slip observer; î is zero
# Sensor samples seen without any plant truth before the measured pose stands in for it.
NO_TRUTH_AFTER = 200
# The marker series of each stop kind of TorqueCommand, and its event text.
STOP_SERIES = {
    CommandKind.WatchdogStop: ("torque/stop_watchdog", "watchdog stop: zero torque (after seq {seq})", "WARN"),
    CommandKind.ShutdownStop: ("torque/stop_shutdown", "shutdown stop: zero torque (after seq {seq})", "WARN"),
    CommandKind.Refused: ("torque/refused", "sample seq {seq} refused by the controller: zero torque", "WARN"),
}
# Series drawn as markers (sparse events) rather than lines.
POINT_SERIES = {leaf for leaf, _, _ in STOP_SERIES.values()} | {"wheel_speed/stop"}
# WheelSpeedCommand `limited` bits (protocol `wheel_speed_limit`): a cap changed the wheel's ω_d.
WHEEL_LIMIT_BITS = {"left": 1 << 0, "right": 1 << 1}
# A truth or reference still unpaired this many steps behind the newest pair lost its partner.
PAIR_WINDOW = 1000
# A re-sent reference (the planner's window, up to its horizon) repeats one of the last this
# many seqs: more than the 1024 references a controller holds ahead of the robot's clock.
RESEND_WINDOW = 1100


def time_column(t_ns) -> rr.TimeColumn:
    """A `sim_time` index column from plant times in nanoseconds (exact, no float rounding)."""
    return rr.TimeColumn(TIMELINE, duration=np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]"))


class Trail:
    """A path kept to at most `max_points` points by doubling its stride when full."""

    def __init__(self, max_points: int = 4000) -> None:
        self.max_points, self.stride, self._n = max_points, 1, 0
        self.points: list[tuple[float, float]] = []
        self.last: tuple[float, float] | None = None

    def extend(self, xs, ys) -> None:
        for x, y in zip(xs, ys):
            if self._n % self.stride == 0:
                self.points.append((float(x), float(y)))
                if len(self.points) > self.max_points:
                    self.points = self.points[::2]
                    self.stride *= 2
            self._n += 1
            self.last = (float(x), float(y))

    def strip(self) -> np.ndarray:
        pts = list(self.points)
        if self.last is not None and (not pts or pts[-1] != self.last):
            pts.append(self.last)
        return np.asarray(pts, dtype=float).reshape(-1, 2)


class RobotLogger:
    """Logs one robot's batches to a recording stream, keeping what spans batches."""

    def __init__(self, rec: rr.RecordingStream, robot: str, run: str | None = None) -> None:
        self.rec, self.robot, self.run = rec, robot, run
        self.root = f"/{robot}" if run is None else f"/{robot}/{run}"
        self.friction_trail: list[tuple[float, float, float]] = []  # (x, y, μ), every 20th step
        self._capped: dict[str, bool] = {}  # wheel -> its wheel-speed command is capped
        self._traction: dict[str, dict] = {}  # wheel -> the traction-limited episode going on
        self._status_t_ns = -1  # t_ns of the newest status in the series
        self._watchdog_seq: int | None = None  # seq of a watchdog stop not yet followed by an Answer
        self.reference_trail, self.actual_trail, self.measured_trail = Trail(), Trail(), Trail()
        self.has_truth = False
        self.styled: set[str] = set()
        self.last_t_ns = 0
        self.torque_mode: ControllerMode | None = None
        self.status_mode: tuple | None = None
        # The controller's count of repeated sensor samples (newest status), None before one.
        self.sensor_duplicate: int | None = None
        self.rejected: collections.Counter = collections.Counter()
        self._sensor_arrival: dict[int, int] = {}  # seq -> arrival_ns
        self._refs: dict[int, tuple[float, float, float]] = {}  # seq -> (x_r, y_r, theta_r)
        self._truth_wait: dict[int, object] = {}  # seq -> PlantTruth without its reference yet
        self._paired_seq = -1  # newest seq with both truth and reference
        self._answer_key: tuple[int, int] | None = None  # (seq, t_ns) of the last Answer
        self._ref_newest, self._ref_recent = -1, set()  # newest reference seq, the last few seen
        self.seqs = SeqTracker()
        self.counts: collections.Counter = collections.Counter()
        # Rerun draws 2D views y-down. A half turn (on a child of the view origin, whose own
        # transform the view would ignore) about x maps (x, y, z) to (x, -y, -z): the floor
        # shows +y up, as on a map, while hovering still reads the true coordinates.
        rec.log(f"{self.root}/floor/map", rr.Transform3D(rotation=rr.RotationAxisAngle(axis=[1, 0, 0], degrees=180)),
                static=True)

    # -- helpers ------------------------------------------------------------------------
    def _path(self, leaf: str) -> str:
        return f"{self.root}/{leaf}"

    def style(self, leaf: str) -> None:
        """The legend name and colour of one series (static, once)."""
        if leaf not in self.styled and leaf in SERIES_STYLE:
            name, color = SERIES_STYLE[leaf]
            style = (rr.SeriesPoints(names=name, colors=[color], markers="cross", marker_sizes=4.0)
                     if leaf in POINT_SERIES else rr.SeriesLines(names=name, colors=[color]))
            self.rec.log(self._path(leaf), style, static=True)
            self.styled.add(leaf)

    def scalars(self, leaf: str, t_ns, values) -> None:
        """One scalar series, column-wise."""
        if len(t_ns) == 0:
            return
        self.style(leaf)
        self.rec.send_columns(
            self._path(leaf),
            indexes=[time_column(t_ns)],
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
        )
        self.counts[leaf] += len(t_ns)

    def event(self, t_ns: int, text: str, level: str = "INFO") -> None:
        """A text event on `/<r>/events` at plant time `t_ns`."""
        self.rec.set_time(TIMELINE, duration=np.timedelta64(int(t_ns), "ns"))
        self.rec.log(self._path("events"), rr.TextLog(text, level=level))

    # -- per kind -----------------------------------------------------------------------
    def log(self, batch: Batch) -> None:
        """Logs everything in one batch."""
        self.has_truth = self.has_truth or bool(batch.of("PlantTruth"))
        self._sensors(batch.of("SensorSample"))
        self._references(batch.of("ReferenceSample"))
        self._truth(batch.of("PlantTruth"))
        self._torques(batch.of("TorqueCommand"))
        self._wheel_speeds(batch.of("WheelSpeedCommand"))
        self._slip(batch.of("SlipEstimate"))
        self._status(batch.of("ControllerStatus"))
        for err, n in batch.rejected.items():
            self.rejected[err] += n
            self.event(self.last_t_ns, f"{n} payload(s) rejected: {err}", "WARN")
        for stream, seqs in self.seqs.take_new_gaps().items():
            shown = ", ".join(str(q) for q in seqs[:5]) + (", …" if len(seqs) > 5 else "")
            self.event(self.last_t_ns, f"{stream}: {len(seqs)} sample(s) never arrived (seq {shown})",
                       "WARN")

    def _sensors(self, items) -> None:
        if not items:
            return
        self.seqs.saw("sensors", items)
        for arrival, m in items:
            self._sensor_arrival[m.seq] = arrival
        if len(self._sensor_arrival) > 100_000:
            for seq in sorted(self._sensor_arrival)[:50_000]:
                del self._sensor_arrival[seq]
        msgs = [m for _, m in items]
        self.last_t_ns = max(self.last_t_ns, msgs[-1].t_ns)
        self.counts["sensors"] += len(msgs)
        t = [m.t_ns for m in msgs]
        self.measured_trail.extend([m.x for m in msgs], [m.y for m in msgs])
        self.rec.set_time(TIMELINE, duration=np.timedelta64(int(t[-1]), "ns"))
        self.rec.log(
            self._path("floor/map/measured"),
            rr.LineStrips2D([self.measured_trail.strip()], colors=[MEASURED_COLOR], radii=[-1.0],
                            labels=["measured"]),
        )
        if not self.has_truth and self.counts["sensors"] > NO_TRUTH_AFTER:
            # A real base (no simulator truth): the measured pose is all there is.
            self._pose(t, [m.x for m in msgs], [m.y for m in msgs], [m.theta for m in msgs])

    def _references(self, items) -> None:
        if not items:
            return
        self.seqs.saw("reference", items)
        msgs = []
        for _, m in items:
            if m.seq < self._paired_seq - PAIR_WINDOW:  # the plant started again from step 0
                self._restart()
            if m.seq < self._ref_newest - PAIR_WINDOW:
                self._ref_recent.clear()
                self._ref_newest = m.seq
            if m.seq in self._ref_recent:  # re-sent with the step's sensor sample: keep the first
                continue
            self._ref_recent.add(m.seq)
            self._ref_newest = max(self._ref_newest, m.seq)
            msgs.append(m)
            self._refs[m.seq] = (m.x_r, m.y_r, m.theta_r)
        if len(self._ref_recent) > 2 * RESEND_WINDOW:
            self._ref_recent = {q for q in self._ref_recent if q > self._ref_newest - RESEND_WINDOW}
        if not msgs:
            return
        t = [m.t_ns for m in msgs]
        self.reference_trail.extend([m.x_r for m in msgs], [m.y_r for m in msgs])
        self.rec.set_time(TIMELINE, duration=np.timedelta64(int(t[-1]), "ns"))
        self.rec.log(
            self._path("floor/map/reference"),
            rr.LineStrips2D([self.reference_trail.strip()], colors=[REFERENCE_COLOR], radii=[-1.5],
                            labels=["reference"]),
        )
        self.scalars("speed/v_r", t, [m.v_r for m in msgs])
        self.scalars("turn/w_r", t, [m.w_r for m in msgs])
        self._match_truth()

    def _pose(self, t, x, y, theta) -> None:
        self.actual_trail.extend(x, y)
        self.rec.set_time(TIMELINE, duration=np.timedelta64(int(t[-1]), "ns"))
        self.rec.log(
            self._path("floor/map/actual"),
            rr.LineStrips2D([self.actual_trail.strip()], colors=[ACTUAL_COLOR], radii=[-2.0],
                            labels=["actual"]),
        )
        pos = np.column_stack([x, y]).astype(float)
        heading = 0.15 * np.column_stack([np.cos(theta), np.sin(theta)])
        n = len(t)
        self.rec.send_columns(
            self._path("floor/map/robot"),
            indexes=[time_column(t)],
            columns=[
                *rr.Points2D.columns(positions=pos).partition([1] * n),
                *rr.Points2D.columns(colors=[ROBOT_COLOR] * n, radii=[-6.0] * n),
            ],
        )
        self.rec.send_columns(
            self._path("floor/map/heading"),
            indexes=[time_column(t)],
            columns=[
                *rr.Arrows2D.columns(origins=pos, vectors=heading).partition([1] * n),
                *rr.Arrows2D.columns(colors=[ROBOT_COLOR] * n),
            ],
        )
        self.counts["floor/map/robot"] += n

    def _truth(self, items) -> None:
        if not items:
            return
        self.has_truth = True
        self.seqs.saw("truth", items)
        msgs = [m for _, m in items]
        t = [m.t_ns for m in msgs]
        self.last_t_ns = max(self.last_t_ns, t[-1])
        self._pose(t, [m.x for m in msgs], [m.y for m in msgs], [m.theta for m in msgs])
        self.scalars("slip/i_l", t, [m.i_l for m in msgs])
        self.scalars("slip/i_r", t, [m.i_r for m in msgs])
        self.scalars("speed/v", t, [m.v for m in msgs])
        self.scalars("turn/w", t, [m.w for m in msgs])
        self.scalars("lateral/v_lat", t, [m.v_lat for m in msgs])
        self._friction(msgs)
        for m in msgs:
            if m.seq < self._paired_seq - PAIR_WINDOW:
                self._restart()
            self._truth_wait[m.seq] = m
        self._match_truth()

    def _friction(self, msgs) -> None:
        """μ under each wheel, and the floor shaded by it along the path (plants that model it)."""
        mu = [m for m in msgs if m.mu_l > 0 or m.mu_r > 0]
        if not mu:
            return
        t = [m.t_ns for m in mu]
        self.scalars("friction/mu_l", t, [m.mu_l for m in mu])
        self.scalars("friction/mu_r", t, [m.mu_r for m in mu])
        self.friction_trail += [(m.x, m.y, 0.5 * (m.mu_l + m.mu_r)) for m in mu if m.seq % 20 == 0]
        if len(self.friction_trail) > 8000:
            self.friction_trail = self.friction_trail[::2]
        if not self.friction_trail:
            return
        pts = np.asarray(self.friction_trail, dtype=float)
        f = np.clip((pts[:, 2] - MU_LOW) / (MU_HIGH - MU_LOW), 0.0, 1.0)[:, None]
        colors = (np.asarray(ICE_COLOR) * (1 - f) + np.asarray(DRY_COLOR) * f).astype(np.uint8)
        self.rec.set_time(TIMELINE, duration=np.timedelta64(int(t[-1]), "ns"))
        self.rec.log(self._path("floor/map/friction"),
                     rr.Points2D(pts[:, :2], colors=colors, radii=[-6.0], draw_order=-10.0))

    def _restart(self) -> None:
        """A new run (seq went back to the start): forget the old run's unpaired samples."""
        self._refs.clear()
        self._truth_wait.clear()
        self._paired_seq = -1
        self._status_t_ns = -1

    def _match_truth(self) -> None:
        """Tracking errors for every truth sample whose reference (same seq) has arrived."""
        seqs = sorted(q for q in self._truth_wait if q in self._refs)
        if not seqs:
            return
        matched = [self._truth_wait.pop(q) for q in seqs]
        refs = [self._refs.pop(q) for q in seqs]
        x_e, y_e, th_e = tracking_errors(
            [m.x for m in matched], [m.y for m in matched], [m.theta for m in matched],
            [r[0] for r in refs], [r[1] for r in refs], [r[2] for r in refs],
        )
        t = [m.t_ns for m in matched]
        self.scalars("errors/x_e", t, x_e)
        self.scalars("errors/y_e", t, y_e)
        self.scalars("errors/theta_e", t, th_e)
        self._paired_seq = max(self._paired_seq, seqs[-1])
        # Partners lost on the way (or a real base with references and no truth): forget them.
        old = self._paired_seq - PAIR_WINDOW
        for waiting in (self._refs, self._truth_wait):
            if len(waiting) > 2 * PAIR_WINDOW or (waiting and min(waiting) < old):
                for q in [q for q in waiting if q < old]:
                    del waiting[q]

    def _new_answer(self, m) -> bool:
        """False for the controller's repeat of its last answer (to a re-sent sample)."""
        key = (m.seq, m.t_ns)
        if key == self._answer_key:
            return False
        self._answer_key = key
        return True

    def _round_trip(self, answers) -> None:
        """Sensor sample → its answer (torque or wheel speed), as seen here [µs]."""
        rtt_t, rtt = [], []
        for arrival, m in answers:
            sent = self._sensor_arrival.pop(m.seq, None)
            if sent is not None:
                rtt_t.append(m.t_ns)
                rtt.append((arrival - sent) / 1e3)
        self.scalars("loop/round_trip_us", rtt_t, rtt)

    def _torques(self, items) -> None:
        if not items:
            return
        answers = []
        for arrival, m in items:
            if not m.kind.is_answer:
                if m.kind is CommandKind.WatchdogStop:
                    self._watchdog_seq = m.seq
                continue
            if self._watchdog_seq is not None and m.seq > self._watchdog_seq:
                self.event(m.t_ns, f"answers resumed at seq {m.seq} after the watchdog stop at seq "
                           f"{self._watchdog_seq}: the controller's wall-clock watchdog fired while "
                           "the plant was only slow (lockstep), not a commanded stop", "WARN")
                self._watchdog_seq = None
            if self._new_answer(m):
                answers.append((arrival, m))
        self.seqs.saw("torque", answers)
        control = [m for _, m in answers]
        t = [m.t_ns for m in control]
        self.scalars("torque/tau_l", t, [m.tau_l for m in control])
        self.scalars("torque/tau_r", t, [m.tau_r for m in control])
        for kind, (leaf, text, level) in STOP_SERIES.items():
            stops = [m for _, m in items if m.kind is kind]
            self.scalars(leaf, [m.t_ns for m in stops], [m.tau_l for m in stops])
            for m in stops:
                self.event(m.t_ns, text.format(seq=m.seq), level)
        self._round_trip(answers)
        for m in control:
            if m.mode != self.torque_mode:
                level = "WARN" if m.mode is ControllerMode.SafeStop else "INFO"
                was = "start" if self.torque_mode is None else self.torque_mode.name
                self.event(m.t_ns, f"torque mode {was} → {m.mode.name} (seq {m.seq})", level)
                self.torque_mode = m.mode

    def _wheel_speeds(self, items) -> None:
        """Output mode `velocity`: the wheel-speed set-points, their stops, the caps' episodes
        and the sensor→command round trip (as for torques)."""
        if not items:
            return
        answers, stops = [], []
        for arrival, m in items:
            if not m.kind.is_answer:
                stops.append(m)
            elif self._new_answer(m):
                answers.append((arrival, m))
        self.seqs.saw("wheel_speed", answers)
        control = [m for _, m in answers]
        t = [m.t_ns for m in control]
        self.scalars("wheel_speed/omega_d_l", t, [m.omega_d_l for m in control])
        self.scalars("wheel_speed/omega_d_r", t, [m.omega_d_r for m in control])
        self.scalars("wheel_speed/stop", [m.t_ns for m in stops], [0.0 for _ in stops])
        for m in stops:
            self.event(m.t_ns, f"{m.kind.name}: zero wheel speed (after seq {m.seq})", "WARN")
        for m in control:
            for wheel, bit in WHEEL_LIMIT_BITS.items():
                capped = bool(m.limited & bit)
                if capped != self._capped.get(wheel, False):
                    self._capped[wheel] = capped
                    self.event(m.t_ns, f"{wheel} wheel speed {'capped' if capped else 'no longer capped'}"
                               f" (seq {m.seq}): [controller.velocity] max_compensation, "
                               "max_wheel_speed or max_wheel_accel", "WARN" if capped else "INFO")
        self._round_trip(answers)

    def _slip(self, items) -> None:
        if not items:
            return
        self.seqs.saw("slip", items)
        msgs = [m for _, m in items]
        # A controller without a slip observer sends î = 0 with NO_OBSERVER: no estimate to draw.
        est = [m for m in msgs if not m.flags & NO_OBSERVER_BIT]
        t = [m.t_ns for m in est]
        self.scalars("slip/i_hat_l", t, [m.i_hat_l for m in est])
        self.scalars("slip/i_hat_r", t, [m.i_hat_r for m in est])
        self.scalars("lateral/v_lat_hat", t, [m.v_lat_hat for m in est])
        for m in msgs:
            for wheel, bit in TRACTION_BITS.items():
                self._traction_episode(wheel, bool(m.flags & bit), m.seq, m.t_ns)

    def _traction_episode(self, wheel: str, on: bool, seq: int, t_ns: int) -> None:
        """One event when traction control starts limiting a wheel and one when it has let go
        for TRACTION_RELEASE_NS (the flag flickers step to step while the slip sits at the peak)."""
        ep = self._traction.get(wheel)
        if on:
            if ep is None:
                self.event(t_ns, f"traction control limits the {wheel} wheel (seq {seq}): slip past the "
                           "tyre's peak, torque backed off", "WARN")
                ep = self._traction[wheel] = {"start": t_ns, "last": t_ns, "steps": 0}
            ep["last"] = t_ns
            ep["steps"] += 1
        elif ep is not None and t_ns - ep["last"] >= TRACTION_RELEASE_NS:
            self.event(t_ns, f"traction control released the {wheel} wheel: limited in {ep['steps']} "
                       f"steps over {(ep['last'] - ep['start']) / 1e9:.2f} s", "INFO")
            del self._traction[wheel]

    def _status(self, items) -> None:
        if not items:
            return
        msgs = [m for _, m in items]
        # The series take one status per plant time: a mode change and the safe-stop heartbeat
        # repeat the last sample's t_ns (their news goes to the events below).
        plotted = []
        for m in msgs:
            if m.t_ns > self._status_t_ns:
                plotted.append(m)
                self._status_t_ns = m.t_ns
        t = [m.t_ns for m in plotted]
        for name in ("x_e", "y_e", "theta_e", "s_l", "s_r"):
            self.scalars(f"status/{name}", t, [getattr(m, name) for m in plotted])
        self.scalars("fwnn/u_hat_l", t, [m.u_hat_l for m in plotted])
        self.scalars("fwnn/u_hat_r", t, [m.u_hat_r for m in plotted])
        self.scalars("loop/compute_us", t, [m.compute_ns / 1e3 for m in plotted])
        for m in msgs:
            dup = m.counters.sensor_duplicate
            if self.sensor_duplicate is not None and dup > self.sensor_duplicate:
                self.event(m.t_ns, f"controller answered {dup - self.sensor_duplicate} repeated sensor "
                           f"sample(s) again ({dup} in all)", "INFO")
            self.sensor_duplicate = dup
            key = (m.mode, m.reason, m.watchdog_trips)
            if key != self.status_mode:
                level = "WARN" if m.mode is ControllerMode.SafeStop else "INFO"
                self.event(
                    m.t_ns,
                    f"controller {m.mode.name} (reason {m.reason.label}, watchdog trips {m.watchdog_trips})",
                    level,
                )
                self.status_mode = key
