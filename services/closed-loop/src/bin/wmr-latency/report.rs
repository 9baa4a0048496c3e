//! The result: one JSON object (`--json`, the last stdout line; docs/performance.md and the
//! `latency` test read its keys) and the human-readable table printed before it. With one
//! profile the object is that profile's [`Report`]; with several ([`Compared`]) it holds one
//! report per profile under `profiles`, and `lowlatency_over_default_p50`.

use serde::Serialize;
use wmr_plant::stats::Percentiles;

use crate::bench::{Measured, Recorded};
use crate::cli::{Args, Transport};
use crate::{PING_LEN, PONG_LEN};
use wmr_link::Profile;

/// One side of the comparison.
#[derive(Debug, Serialize)]
pub struct Side {
    #[serde(flatten)]
    pub p: Percentiles,
    /// Samples whose answer never came (not in the histogram).
    pub lost: u64,
    /// Payload sent / answered [bytes].
    pub bytes_out: usize,
    pub bytes_in: usize,
}

impl Side {
    fn new(r: &Recorded) -> Side {
        Side {
            p: r.latency.percentiles(),
            lost: r.lost,
            bytes_out: PING_LEN,
            bytes_in: PONG_LEN,
        }
    }
}

#[derive(Debug, Serialize)]
pub struct Report {
    pub transport: Transport,
    /// Transport profile of every process of this measurement.
    pub profile: Profile,
    /// Scenario driving the loop.
    pub scenario: String,
    /// Controller kind, as the controller reports it.
    pub controller: String,
    pub rate_hz: f64,
    pub warmup: u64,
    pub samples: u64,
    #[serde(rename = "loop")]
    pub loop_: Side,
    pub raw: Side,
    /// With `--kernel`: plain kernel TCP ping-pong, same sizes, same ticks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kernel: Option<Side>,
    pub ratio_p50: f64,
    pub ratio_p99: f64,
    pub ratio_p999: f64,
    /// CPU use of the controller process over the measured part [% of one core].
    pub controller_cpu_pct: Option<f64>,
    pub wall_s: f64,
}

impl Report {
    /// The report of a run of `args` on `scenario` against `controller`.
    pub fn new(
        args: &Args,
        profile: Profile,
        scenario: &str,
        controller: String,
        m: &Measured,
    ) -> Report {
        let (lp, rp) = (Side::new(&m.plant), Side::new(&m.raw));
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
        Report {
            transport: args.transport,
            profile,
            scenario: scenario.to_string(),
            controller,
            rate_hz: args.rate_hz,
            warmup: args.warmup,
            samples: args.samples,
            ratio_p50: ratio(lp.p.p50_us, rp.p.p50_us),
            ratio_p99: ratio(lp.p.p99_us, rp.p.p99_us),
            ratio_p999: ratio(lp.p.p999_us, rp.p.p999_us),
            loop_: lp,
            raw: rp,
            kernel: args.kernel.then(|| Side::new(&m.kernel)),
            controller_cpu_pct: m.controller_cpu_pct,
            wall_s: m.wall_s,
        }
    }

    /// The table.
    pub fn render(&self) -> String {
        let row = |name: &str, s: &Side| {
            format!(
                "{name:<5} {:>7} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>5}\n",
                s.p.n, s.p.p50_us, s.p.p90_us, s.p.p99_us, s.p.p999_us, s.p.max_us, s.lost
            )
        };
        let mut out = format!(
            "wmr-latency: transport {:?}, profile {}, scenario {}, controller {}, {} Hz, {} samples after {} warm-up\n",
            self.transport, self.profile.name(), self.scenario, self.controller, self.rate_hz, self.samples, self.warmup
        );
        out += "side        n   p50[us]   p90[us]   p99[us] p99.9[us]   max[us]  lost\n";
        out += &row("loop", &self.loop_);
        out += &row("raw", &self.raw);
        if let Some(k) = &self.kernel {
            out += &row("tcp", k);
        }
        out += &format!(
            "ratio loop/raw: p50 {:.2}x  p99 {:.2}x  p99.9 {:.2}x\n",
            self.ratio_p50, self.ratio_p99, self.ratio_p999
        );
        if let Some(c) = self.controller_cpu_pct {
            out += &format!("controller CPU: {c:.1} % of one core\n");
        }
        out
    }
}

/// The reports of one run, one per profile.
#[derive(Debug)]
pub struct Compared {
    pub reports: Vec<Report>,
    /// The lowlatency loop's p50 over the default loop's, when both were measured.
    pub lowlatency_over_default_p50: Option<f64>,
}

impl Compared {
    /// The comparison of `reports`.
    pub fn new(reports: Vec<Report>) -> Compared {
        let p50 = |p: Profile| {
            reports
                .iter()
                .find(|r| r.profile == p)
                .map(|r| r.loop_.p.p50_us)
        };
        let lowlatency_over_default_p50 = match (p50(Profile::Lowlatency), p50(Profile::Default)) {
            (Some(l), Some(d)) if d > 0.0 => Some(l / d),
            _ => None,
        };
        Compared {
            reports,
            lowlatency_over_default_p50,
        }
    }

    /// The JSON object: the report itself for one profile, else every report by profile.
    pub fn json(&self) -> String {
        if let [one] = self.reports.as_slice() {
            return serde_json::to_string(one).expect("plain data");
        }
        let mut profiles = serde_json::Map::new();
        for r in &self.reports {
            profiles.insert(
                r.profile.name().to_string(),
                serde_json::to_value(r).expect("plain data"),
            );
        }
        serde_json::json!({
            "profiles": profiles,
            "lowlatency_over_default_p50": self.lowlatency_over_default_p50,
        })
        .to_string()
    }
}
