//! The calibration drive of `wmr-calibrate` and its run on a scenario's simulated plant or,
//! over Zenoh, on a robot.
//!
//! [`CalibrationDrive`] is a reference a controller tracks gently: from rest at the start
//! pose, up to V (0.3 m/s) over `ramp_s` (1 s) and straight until `straight_s` (2 s), then an
//! arc left at +W (0.5 rad/s) and an arc right at −W, each `arc_s` (3 s) from ramp start to
//! ramp start, and a stop: 9 s in all. Every change of v or w is a half-cosine ramp (v over
//! `ramp_s`, w over `turn_ramp_s`, 1 s), so v̇ ≤ π V/(2 ramp_s) = 0.47 m/s² and
//! ẇ ≤ π W/turn_ramp_s = 1.6 rad/s² (at the left-to-right reversal). The estimator leaves
//! those ramps out (the tyres slip while they carry the force of an acceleration) and fits
//! the steady parts: the straight one separates the wheels through the heading, the arcs give
//! the turning the fit requires (≈ 2 rad of steady turning in all). The path returns to the
//! start heading and stays within 1.8 m ahead and 1.1 m to the left of the start.
//!
//! [`run_drive`] runs it closed loop in one process on the scenario's `[plant]` (its robot,
//! sensors with their noise and bias, faults) with the scenario's fwnn-smo controller,
//! feeding every measurement to a [`Calibrator`]; [`calibrate_scenario`] adds the fit. The
//! plant starts at rest at the scenario's initial pose and runs for the drive plus
//! `settle_s`; the rest of the scenario (its planner, its duration) is not used.
//!
//! [`run_live`] drives a robot over Zenoh instead: it stands in for `wmr-planner` (publishing
//! the drive on the robot's clock from the robot's pose) and listens to the robot's sensors.

use crate::scenario::Scenario;
use wmr_control::calibration::{Calibration, CalibrationConfig, CalibrationError, Calibrator};
use wmr_control::{Controller, ControllerKind};
use wmr_model::Reference;
use wmr_sim::{PlantSpec, Simulation};

/// The calibration drive: speeds as functions of drive time t [s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationDrive {
    /// Cruise speed V [m/s].
    pub v: f64,
    /// Yaw rate of the arcs W [rad/s] (left +W, then right −W).
    pub w: f64,
    /// Time from the start to the first arc's ramp (the straight part, ramp-up included) [s].
    pub straight_s: f64,
    /// Length of each arc, ramp start to ramp start [s].
    pub arc_s: f64,
    /// Length of the ramps of v (start, stop) [s].
    pub ramp_s: f64,
    /// Length of the ramps of w (into the left arc, left to right, out of the right arc) [s].
    pub turn_ramp_s: f64,
    /// Time at rest after the stop, kept in the run [s].
    pub settle_s: f64,
}

impl Default for CalibrationDrive {
    fn default() -> Self {
        CalibrationDrive {
            v: 0.3,
            w: 0.5,
            straight_s: 2.0,
            arc_s: 3.0,
            ramp_s: 1.0,
            turn_ramp_s: 1.0,
            settle_s: 0.5,
        }
    }
}

/// Half-cosine step 0 → 1 over u ∈ [0, 1], and its derivative d/du.
fn step(u: f64) -> (f64, f64) {
    if u <= 0.0 {
        (0.0, 0.0)
    } else if u >= 1.0 {
        (1.0, 0.0)
    } else {
        let a = std::f64::consts::PI * u;
        (0.5 * (1.0 - a.cos()), 0.5 * std::f64::consts::PI * a.sin())
    }
}

impl CalibrationDrive {
    /// Check the values.
    pub fn validate(&self) -> Result<(), String> {
        let f = [
            self.v,
            self.w,
            self.straight_s,
            self.arc_s,
            self.ramp_s,
            self.turn_ramp_s,
            self.settle_s,
        ];
        if !f.iter().all(|x| x.is_finite()) {
            return Err("drive parameters must be finite".into());
        }
        if !(self.v > 0.0 && self.v <= 2.0) {
            return Err(format!(
                "drive speed v must be in (0, 2] m/s, got {}",
                self.v
            ));
        }
        if self.w.abs() > 3.0 {
            return Err(format!(
                "drive yaw rate |w| must be ≤ 3 rad/s, got {}",
                self.w
            ));
        }
        if !(self.ramp_s > 0.0
            && self.turn_ramp_s > 0.0
            && self.straight_s >= self.ramp_s
            && self.arc_s >= self.turn_ramp_s)
        {
            return Err(
                "need ramp_s, turn_ramp_s > 0, straight_s ≥ ramp_s and arc_s ≥ turn_ramp_s".into(),
            );
        }
        if self.settle_s < 0.0 || self.duration_s() > 600.0 {
            return Err("settle_s must be ≥ 0 and the drive at most 600 s".into());
        }
        Ok(())
    }

    /// Time the stop ends (after it, v = w = 0) [s].
    pub fn duration_s(&self) -> f64 {
        self.straight_s + 2.0 * self.arc_s + self.ramp_s.max(self.turn_ramp_s)
    }

    /// (v [m/s], w [rad/s], v̇ [m/s²], ẇ [rad/s²]) at drive time t [s].
    pub fn speeds(&self, t: f64) -> [f64; 4] {
        let (t1, t2) = (self.straight_s, self.straight_s + self.arc_s);
        let t3 = t2 + self.arc_s;
        let (h, g) = (self.ramp_s, self.turn_ramp_s);
        let ((a0, d0), (b3, e3)) = (step(t / h), step((t - t3) / h));
        let s = |t0: f64| step((t - t0) / g);
        let ((a1, d1), (a2, d2), (a3, d3)) = (s(t1), s(t2), s(t3));
        let (vv, ww) = (self.v, self.w);
        [
            vv * (a0 - b3),
            ww * (a1 - 2.0 * a2 + a3),
            vv * (d0 - e3) / h,
            ww * (d1 - 2.0 * d2 + d3) / g,
        ]
    }

    /// The reference at drive times k·dt, k = 0..n, from the start pose `[x, y, θ]`
    /// ([m, m, rad]), `t_ns` = k·dt_ns; the pose by RK4 of the unicycle (4 steps per dt).
    pub fn references(&self, start: [f64; 3], dt_ns: u64, n: usize) -> Vec<Reference> {
        let dt = dt_ns as f64 * 1e-9;
        let [mut x, mut y, mut th] = start;
        let mut out = Vec::with_capacity(n);
        let f = |t: f64, th: f64| {
            let [v, w, _, _] = self.speeds(t);
            [v * th.cos(), v * th.sin(), w]
        };
        for k in 0..n {
            let t = k as f64 * dt;
            let [v, w, vd, wd] = self.speeds(t);
            out.push(Reference {
                t_ns: k as u64 * dt_ns,
                x_r: x,
                y_r: y,
                theta_r: th,
                v_r: v,
                w_r: w,
                v_r_dot: vd,
                w_r_dot: wd,
            });
            let sub = 4;
            let h = dt / sub as f64;
            for j in 0..sub {
                let t0 = t + j as f64 * h;
                let k1 = f(t0, th);
                let k2 = f(t0 + h / 2.0, th + h / 2.0 * k1[2]);
                let k3 = f(t0 + h / 2.0, th + h / 2.0 * k2[2]);
                let k4 = f(t0 + h, th + h * k3[2]);
                x += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
                y += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
                th += h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]);
            }
        }
        out
    }
}

/// The scenario's plant for the drive: at rest at its initial pose, running for the drive
/// plus the settle time.
pub fn drive_plant(s: &Scenario, drive: &CalibrationDrive) -> Result<PlantSpec, String> {
    drive.validate()?;
    let mut p = s.plant.clone();
    p.initial.v = 0.0;
    p.initial.w = 0.0;
    p.duration_s = drive.duration_s() + drive.settle_s;
    p.validate().map_err(|e| e.to_string())?;
    Ok(p)
}

/// The calibration settings for a scenario: its controller's nominal robot (the scales are
/// relative to `[controller] robot.r`).
pub fn calibration_config(s: &Scenario) -> CalibrationConfig {
    CalibrationConfig::for_robot(&s.controller_config(ControllerKind::FwnnSmo).robot)
}

/// What a simulated calibration drive collected.
#[derive(Clone, Debug)]
pub struct DriveRun {
    /// Every measurement of the drive, pushed.
    pub calibrator: Calibrator,
    /// Periods run.
    pub steps: u64,
    /// Largest distance of the true position from the reference [m].
    pub max_position_error_m: f64,
    /// Drive time of that largest error [s].
    pub max_position_error_at_s: f64,
    /// True if the plant or the controller failed (diverged, numerical fault).
    pub failed: bool,
}

/// Run the drive closed loop on the scenario's plant with its fwnn-smo controller, collecting
/// the measurements with the settings `cfg`.
pub fn run_drive(
    s: &Scenario,
    drive: &CalibrationDrive,
    cfg: CalibrationConfig,
) -> Result<DriveRun, String> {
    let plant = drive_plant(s, drive)?;
    let mut sim = Simulation::new(&plant).map_err(|e| e.to_string())?;
    let mut ctrl = Controller::new(&s.controller_config(ControllerKind::FwnnSmo))
        .map_err(|e| e.to_string())?;
    let i = plant.initial;
    let refs = drive.references([i.x, i.y, i.theta], plant.dt_ns(), plant.steps() as usize);
    let mut cal = Calibrator::new(cfg);
    let (mut max_err, mut max_at, mut failed) = (0.0f64, 0.0, false);
    for r in &refs {
        if sim.is_done() {
            break;
        }
        let st = sim.sample();
        cal.push(&st.measurement);
        let out = ctrl.step(&st.measurement, r);
        failed |= out.numerical_fault;
        sim.apply(out.tau);
        let [x, y, _] = st.truth.pose;
        let e = (x - r.x_r).hypot(y - r.y_r);
        if e > max_err {
            (max_err, max_at) = (e, r.t_ns as f64 * 1e-9);
        }
    }
    Ok(DriveRun {
        calibrator: cal,
        steps: sim.step_index(),
        max_position_error_m: max_err,
        max_position_error_at_s: max_at,
        failed: failed || sim.diverged(),
    })
}

/// Why a simulated calibration gave no result.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The drive could not be run (bad drive or plant, controller or plant failure).
    #[error("calibration drive: {0}")]
    Drive(String),
    /// The drive ran but the fit refused it.
    #[error(transparent)]
    Fit(#[from] CalibrationError),
}

/// Run the drive on the scenario's plant and fit the calibration.
pub fn calibrate_scenario(
    s: &Scenario,
    drive: &CalibrationDrive,
    cfg: CalibrationConfig,
) -> Result<(Calibration, DriveRun), CalibrateError> {
    let run = run_drive(s, drive, cfg).map_err(CalibrateError::Drive)?;
    if run.failed {
        return Err(CalibrateError::Drive(
            "the plant diverged or the controller faulted during the drive".into(),
        ));
    }
    let c = run.calibrator.estimate()?;
    Ok((c, run))
}

/// A TOML config (the controller service's, or a scenario: both keep the controller's keys
/// under `[controller]`) with the calibration's keys set: `controller.encoder_scale` and, if
/// estimated, `controller.estimator.ground_speed_bias` (replacing any earlier values). The
/// fragment cannot simply be appended to such a file: TOML forbids a second `[controller]`
/// table. The result is re-serialised (its comments are not kept); its `[controller]` table
/// must still make a valid `ControllerConfig`.
pub fn merge_into(config: &str, cal: &Calibration) -> Result<String, String> {
    let mut doc: toml::Table = toml::from_str(config).map_err(|e| e.to_string())?;
    let table = |v: &mut toml::Value, name: &str| -> Result<(), String> {
        v.as_table_mut()
            .map(|_| ())
            .ok_or_else(|| format!("{name} is not a table"))
    };
    let ctl = doc
        .entry("controller")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    table(ctl, "controller")?;
    let ctl = ctl.as_table_mut().expect("checked");
    let [l, r] = cal.scales();
    ctl.insert(
        "encoder_scale".into(),
        toml::Value::Array(vec![toml::Value::Float(l), toml::Value::Float(r)]),
    );
    if let Some(b) = cal.ground_speed_bias {
        let est = ctl
            .entry("estimator")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table(est, "controller.estimator")?;
        est.as_table_mut()
            .expect("checked")
            .insert("ground_speed_bias".into(), toml::Value::Float(b.value));
    }
    let cfg: wmr_control::ControllerConfig = toml::Value::Table(ctl.clone())
        .try_into()
        .map_err(|e: toml::de::Error| format!("[controller]: {e}"))?;
    cfg.validate().map_err(|e| e.to_string())?;
    toml::to_string(&doc).map_err(|e| e.to_string())
}

/// A live calibration over Zenoh: the robot, the link, the reference grid.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    /// Robot id (`wmr/<robot>/…`).
    pub robot: String,
    /// Zenoh options.
    pub zenoh: wmr_link::ZenohArgs,
    /// Grid period of the published references = the base's sample period [s].
    pub period_s: f64,
    /// References are kept published this far ahead of the newest sample's time [s].
    pub horizon_s: f64,
    /// The references start this long after the first sample with a pose (robot clock) [s]:
    /// time for the first one to reach the controller.
    pub lead_s: f64,
    /// Before the drive, the references hold the robot at rest where it stood for this long
    /// (the controller takes over, from rest, before anything moves) [s].
    pub hold_s: f64,
    /// Give up when no sensor sample arrives for this long (wall clock) [s].
    pub timeout_s: f64,
}

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions {
            robot: "r1".into(),
            zenoh: wmr_link::ZenohArgs::default(),
            period_s: 1e-3,
            horizon_s: 1.0,
            lead_s: 0.1,
            hold_s: 1.0,
            timeout_s: 5.0,
        }
    }
}

/// What a live drive collected, and what the controller service said about itself.
#[derive(Clone, Debug)]
pub struct LiveRun {
    /// The samples and tracking error (measured pose against the reference) of the drive.
    pub run: DriveRun,
    /// The controller's nominal robot (from its config queryable): the scales refer to its r.
    pub nominal: wmr_model::RobotParams,
    /// The `encoder_scale` the controller applies now (the estimate replaces it: the
    /// samples are the base's raw encoders).
    pub applied_scale: Option<[f64; 2]>,
    /// Robot time the drive (after the hold) started at [ns].
    pub origin_ns: u64,
}

/// Drive a live robot through the calibration drive: ask its controller service for the
/// nominal robot (`wmr/<robot>/config`), subscribe to `wmr/<robot>/sensors`, publish the
/// drive on `wmr/<robot>/reference` as `wmr-planner` does (a grid of `period_s` on the robot's
/// clock, seq = grid index, kept `horizon_s` ahead of the newest sample), starting `lead_s`
/// after the first sample with a pose with `hold_s` at rest at that pose, then the drive from
/// it, and collect every sample until the drive and its settle time are over. `cfg` gives the fit settings; its r, b are replaced by
/// the controller's. Declares `wmr/<robot>/alive/planner` once it listens (a harness starts
/// the base after it). No other planner may publish for the robot meanwhile.
pub fn run_live(
    opts: &LiveOptions,
    drive: &CalibrationDrive,
    cfg: CalibrationConfig,
) -> Result<LiveRun, String> {
    use std::time::Duration;
    use wmr_link::{open_session, publisher, Role, Stream};
    use wmr_protocol::{decode, encode_into, keys, SensorSample};
    use zenoh::Wait;

    drive.validate()?;
    if !(opts.period_s.is_finite() && (1e-5..=1.0).contains(&opts.period_s)) {
        return Err("period_s must be in [1e-5, 1] s".into());
    }
    if !([opts.lead_s, opts.hold_s]
        .iter()
        .all(|x| x.is_finite() && *x >= 0.0)
        && opts.hold_s <= 60.0
        && opts.lead_s <= opts.horizon_s)
    {
        return Err("need 0 ≤ lead_s ≤ horizon_s and 0 ≤ hold_s ≤ 60 s".into());
    }
    if !(opts.horizon_s.is_finite() && (0.05..=3.0).contains(&opts.horizon_s)) {
        return Err(
            "horizon_s must be in [0.05, 3] s (the controller holds 4 s of references)".into(),
        );
    }
    keys::check_robot_id(&opts.robot).map_err(|e| e.to_string())?;
    let robot = opts.robot.as_str();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(|e| format!("tokio runtime: {e}"))?;
    rt.block_on(async {
        let session = open_session(&opts.zenoh, Role::Client)
            .await
            .map_err(|e| e.to_string())?;
        // The controller's nominal robot: the scales are relative to its r.
        let no_controller = || {
            format!(
                "no controller service answers on {}: start it first",
                keys::config(robot)
            )
        };
        let replies = session
            .get(keys::config(robot))
            .timeout(Duration::from_secs(5))
            .await
            .map_err(|e| e.to_string())?;
        let reply = replies.recv_async().await.map_err(|_| no_controller())?;
        let body = reply.result().map_err(|_| no_controller())?;
        let json: serde_json::Value = serde_json::from_slice(&body.payload().to_bytes())
            .map_err(|e| format!("config reply: {e}"))?;
        let controller = &json["config"]["controller"];
        let nominal: wmr_model::RobotParams =
            serde_json::from_value(controller["robot"].clone())
                .map_err(|e| format!("config reply has no controller robot: {e}"))?;
        let applied_scale = serde_json::from_value(controller["encoder_scale"].clone()).ok();
        let mut cfg = cfg;
        cfg.r = nominal.r;
        cfg.b = nominal.b;

        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<SensorSample>();
        let _sensors = session
            .declare_subscriber(keys::sensors(robot))
            .callback(move |s| {
                if let Ok(m) = decode::<SensorSample>(&s.payload().to_bytes()) {
                    let _ = tx.send(m);
                }
            })
            .await
            .map_err(|e| e.to_string())?;
        let refs_pub = publisher(&session, Stream::Reference, robot)
            .await
            .map_err(|e| e.to_string())?;
        // Publish nothing before the controller's reference subscriber matches: it would be lost.
        let matched = async {
            loop {
                match refs_pub.matching_status().await {
                    Ok(m) if m.matching() => return Ok(()),
                    Ok(_) => tokio::time::sleep(Duration::from_millis(10)).await,
                    Err(e) => return Err(e.to_string()),
                }
            }
        };
        tokio::time::timeout(Duration::from_secs(10), matched)
            .await
            .map_err(|_| {
                format!(
                    "the controller does not subscribe to {}",
                    keys::reference(robot)
                )
            })??;
        // Stand in for the planner: a harness starts the base once this token is up.
        let _alive = session
            .liveliness()
            .declare_token(keys::planner_alive(robot))
            .await
            .map_err(|e| e.to_string())?;

        let period_ns = (opts.period_s * 1e9).round() as u64;
        let horizon_ns = (opts.horizon_s * 1e9).round() as u64;
        let total_s = drive.duration_s() + drive.settle_s;
        let n = (total_s / opts.period_s).ceil() as usize + 1;
        let n_hold = (opts.hold_s / opts.period_s).round() as usize;
        let hold_ns = n_hold as u64 * period_ns;
        let lead_ns = (opts.lead_s * 1e9).round() as u64;
        let end_ns = hold_ns + (total_s * 1e9).round() as u64;
        let timeout = Duration::from_secs_f64(opts.timeout_s.max(0.1));
        let mut cal = Calibrator::new(cfg);
        let mut origin: Option<(u64, Vec<Reference>)> = None;
        let (mut next_k, mut max_err, mut max_at) = (0usize, 0.0f64, 0.0);
        let mut buf = Vec::with_capacity(128);
        loop {
            let s = match tokio::time::timeout(timeout, rx.recv()).await {
                Ok(Some(s)) => s,
                Ok(None) => return Err("the sensor subscription closed".into()),
                Err(_) => {
                    return Err(format!(
                        "no sensor sample on {} for {:.1} s",
                        keys::sensors(robot),
                        timeout.as_secs_f64()
                    ))
                }
            };
            let m = wmr_controller::wire::measurement(&s);
            cal.push(&m);
            let pose = wmr_model::measured::POSITION | wmr_model::measured::HEADING;
            if origin.is_none() && m.valid & pose == pose {
                // Grid times from the origin: the hold at rest, then the drive.
                let hold = (0..n_hold).map(|k| Reference {
                    t_ns: k as u64 * period_ns,
                    x_r: m.x,
                    y_r: m.y,
                    theta_r: m.theta,
                    ..Reference::default()
                });
                let drive_refs = drive
                    .references([m.x, m.y, m.theta], period_ns, n)
                    .into_iter()
                    .map(|r| Reference {
                        t_ns: r.t_ns + hold_ns,
                        ..r
                    });
                origin = Some((m.t_ns + lead_ns, hold.chain(drive_refs).collect()));
            }
            let Some((o, refs)) = &origin else { continue };
            while next_k < refs.len() && o + refs[next_k].t_ns <= m.t_ns + horizon_ns {
                let r = refs[next_k];
                let msg = wmr_planner::wire::reference_sample(
                    next_k as u64,
                    &wmr_model::Reference {
                        t_ns: o + r.t_ns,
                        ..r
                    },
                );
                encode_into(&msg, &mut buf);
                refs_pub.put(&buf[..]).wait().map_err(|e| e.to_string())?;
                next_k += 1;
            }
            if m.t_ns >= o + hold_ns && m.valid & wmr_model::measured::POSITION != 0 {
                let k = (((m.t_ns - o) as f64) / period_ns as f64).round() as usize;
                if let Some(r) = refs.get(k) {
                    let e = (m.x - r.x_r).hypot(m.y - r.y_r);
                    if e > max_err {
                        (max_err, max_at) = (e, (r.t_ns - hold_ns) as f64 * 1e-9);
                    }
                }
            }
            if m.t_ns >= o + end_ns {
                let origin_ns = o + hold_ns;
                drop(_alive);
                drop(_sensors);
                let _ = session.close().await;
                return Ok(LiveRun {
                    run: DriveRun {
                        steps: cal.samples() as u64,
                        calibrator: cal,
                        max_position_error_m: max_err,
                        max_position_error_at_s: max_at,
                        failed: false,
                    },
                    nominal,
                    applied_scale,
                    origin_ns,
                });
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference is a unicycle path: ẋ = v cos θ, ẏ = v sin θ, θ̇ = w, and v̇, ẇ are the
    /// derivatives of v, w; it starts and ends at rest and turns left, then right, equally.
    #[test]
    fn the_drive_is_self_consistent() {
        let d = CalibrationDrive::default();
        d.validate().unwrap();
        let dt_ns = 1_000_000;
        let n = ((d.duration_s() + d.settle_s) * 1e3) as usize;
        let r = d.references([1.0, 0.0, 0.5], dt_ns, n);
        assert_eq!(r.len(), n);
        for k in 1..n - 1 {
            let (a, b, c) = (r[k - 1], r[k], r[k + 1]);
            let dx = (c.x_r - a.x_r) / 2e-3;
            let dy = (c.y_r - a.y_r) / 2e-3;
            assert!((dx - b.v_r * b.theta_r.cos()).abs() < 1e-5, "k {k}");
            assert!((dy - b.v_r * b.theta_r.sin()).abs() < 1e-5, "k {k}");
            assert!(((c.theta_r - a.theta_r) / 2e-3 - b.w_r).abs() < 1e-5);
            // (the ramps' second derivative jumps at their ends: O(dt) there)
            assert!(((c.v_r - a.v_r) / 2e-3 - b.v_r_dot).abs() < 5e-3);
            assert!(((c.w_r - a.w_r) / 2e-3 - b.w_r_dot).abs() < 5e-3);
        }
        assert_eq!(d.speeds(0.0), [0.0; 4]);
        assert!(d.speeds(d.duration_s()).iter().all(|v| v.abs() < 1e-12));
        assert!((d.speeds(1.0)[0] - 0.3).abs() < 1e-12);
        assert!((d.speeds(4.0)[1] - 0.5).abs() < 1e-12);
        assert!((d.speeds(7.0)[1] + 0.5).abs() < 1e-12);
        // Left 1.5 rad, right 1.5 rad: back to the start heading.
        assert!((r[n - 1].theta_r - 0.5).abs() < 1e-9);
    }

    /// The keys are set in `[controller]` (created if absent) and replace earlier values;
    /// a `controller` that is not a table, or a result the controller refuses, is an error.
    #[test]
    fn merge_sets_the_two_keys() {
        use wmr_control::calibration::Estimate;
        let e = |value| Estimate { value, se: 1e-4 };
        let mut cal = Calibration {
            encoder_scale: [e(1.05), e(0.98)],
            half_track_scale: None,
            ground_speed_bias: Some(e(0.01)),
            bias_spread: 0.0,
            samples: 1,
            windows: 1,
            unsteady: 0,
            distance_m: 1.0,
            turn_rad: 1.0,
            residual_m: 0.0,
            residual_rad: 0.0,
            residual_max_m: 0.0,
        };
        let m: toml::Table =
            toml::from_str(&merge_into("[service]\nx = 1\n", &cal).unwrap()).unwrap();
        assert_eq!(m["service"]["x"].as_integer(), Some(1));
        assert_eq!(m["controller"]["encoder_scale"][1].as_float(), Some(0.98));
        assert_eq!(
            m["controller"]["estimator"]["ground_speed_bias"].as_float(),
            Some(0.01)
        );
        let old = "[controller]\nencoder_scale = [1.2, 1.2]\ntorque_limit = 2.0\n[controller.estimator]\nground_speed_bias = 0.5\nk_v = 0.0\n";
        let m: toml::Table = toml::from_str(&merge_into(old, &cal).unwrap()).unwrap();
        assert_eq!(m["controller"]["encoder_scale"][0].as_float(), Some(1.05));
        assert_eq!(m["controller"]["torque_limit"].as_float(), Some(2.0));
        assert_eq!(
            m["controller"]["estimator"]["ground_speed_bias"].as_float(),
            Some(0.01)
        );
        assert_eq!(m["controller"]["estimator"]["k_v"].as_float(), Some(0.0));
        assert!(merge_into("controller = 3\n", &cal).is_err());
        assert!(merge_into("[controller]\nbogus = 1\n", &cal).is_err());
        cal.encoder_scale[0].value = 3.0;
        assert!(
            merge_into("", &cal).is_err(),
            "out of the controller's range"
        );
    }
}
