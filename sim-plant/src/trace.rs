//! The plant's own record of a run: per period the true state, slip and the torque applied,
//! as a CSV that round-trips exactly (f64 printed with `{}`).
//!
//! Columns: `step,t,t_ns,x,y,theta,eta_l,eta_r,omega_l,omega_r,i_l,i_r,tau_l,tau_r,v_lat,mu_l,mu_r`
//! (the MuJoCo plant writes the same 17): η = ground-referred wheel speed (v_k/r, nominal r),
//! ω = encoder wheel speed, i = true slip (relative to the true radius, `[plant.wheels]`),
//! v_lat = lateral velocity of the axle midpoint (+ left), μ = the floor's friction under each
//! wheel (0: not modelled). Files of the 14 columns before `v_lat` (older plants) are still
//! read, with v_lat = μ = 0. The closed-loop crate evaluates a cross-process run from this
//! file and the planner's path.

use crate::plant::State;
use std::io::{BufRead, Write};
use std::path::Path;

/// The CSV header line.
pub const CSV_HEADER: &str =
    "step,t,t_ns,x,y,theta,eta_l,eta_r,omega_l,omega_r,i_l,i_r,tau_l,tau_r,v_lat,mu_l,mu_r";

/// The header of the older 14-column files (no lateral slip, no floor).
pub const CSV_HEADER_14: &str =
    "step,t,t_ns,x,y,theta,eta_l,eta_r,omega_l,omega_r,i_l,i_r,tau_l,tau_r";

/// One period of the record.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TraceRow {
    /// Period index.
    pub k: u64,
    /// Sample time [ns].
    pub t_ns: u64,
    /// State at the start of the period [x, y, θ, η_l, η_r].
    pub state: State,
    /// Encoder wheel speeds ω [rad/s].
    pub omega: [f64; 2],
    /// True slip ratios [1].
    pub slip: [f64; 2],
    /// Torque applied over the period [N·m].
    pub tau: [f64; 2],
    /// Lateral velocity of the axle midpoint, robot frame, + left [m/s].
    pub v_lat: f64,
    /// Friction coefficient under [left, right] [1] (0: not modelled).
    pub mu: [f64; 2],
}

/// Every period of a run, in order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    rows: Vec<TraceRow>,
}

impl Trace {
    /// An empty trace with room for `n` periods.
    pub fn with_capacity(n: usize) -> Self {
        Trace {
            rows: Vec::with_capacity(n),
        }
    }
    /// Append a period.
    pub fn push(&mut self, row: TraceRow) {
        self.rows.push(row);
    }
    /// The periods.
    pub fn rows(&self) -> &[TraceRow] {
        &self.rows
    }

    /// Write the CSV.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(f, "{CSV_HEADER}")?;
        for r in &self.rows {
            let s = r.state;
            writeln!(
                f,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                r.k,
                r.t_ns as f64 * 1e-9,
                r.t_ns,
                s[0],
                s[1],
                s[2],
                s[3],
                s[4],
                r.omega[0],
                r.omega[1],
                r.slip[0],
                r.slip[1],
                r.tau[0],
                r.tau[1],
                r.v_lat,
                r.mu[0],
                r.mu[1]
            )?;
        }
        f.flush()
    }

    /// Read a CSV written by [`Trace::write_csv`] (or an older 14-column one).
    pub fn read_csv(path: &Path) -> std::io::Result<Trace> {
        let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidData, m);
        let f = std::io::BufReader::new(std::fs::File::open(path)?);
        let mut lines = f.lines();
        let header = lines.next().transpose()?.unwrap_or_default();
        let cols = match header.as_str() {
            CSV_HEADER => 17,
            CSV_HEADER_14 => 14,
            _ => return Err(bad(format!("not a plant trace: header {header:?}"))),
        };
        let mut rows = Vec::new();
        for (n, line) in lines.enumerate() {
            let line = line?;
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != cols {
                return Err(bad(format!("line {}: {} fields", n + 2, f.len())));
            }
            let num = |i: usize| {
                f[i].parse::<f64>()
                    .map_err(|e| bad(format!("line {}: {e}", n + 2)))
            };
            let int = |i: usize| {
                f[i].parse::<u64>()
                    .map_err(|e| bad(format!("line {}: {e}", n + 2)))
            };
            rows.push(TraceRow {
                k: int(0)?,
                t_ns: int(2)?,
                state: [num(3)?, num(4)?, num(5)?, num(6)?, num(7)?],
                omega: [num(8)?, num(9)?],
                slip: [num(10)?, num(11)?],
                tau: [num(12)?, num(13)?],
                v_lat: if cols == 17 { num(14)? } else { 0.0 },
                mu: if cols == 17 {
                    [num(15)?, num(16)?]
                } else {
                    [0.0; 2]
                },
            });
        }
        Ok(Trace { rows })
    }
}
