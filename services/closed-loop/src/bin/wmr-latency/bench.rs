//! The measurement: ticks paced at `--rate-hz`, each one loop round trip and one raw ping
//! (their order alternating, so neither always runs right after the other) per transport
//! profile and, with `--kernel`, one kernel TCP ping, so that all of them see the same
//! machine. The warm-up
//! ticks are not recorded; the controller's CPU time is sampled over the recorded ones.

use std::time::{Duration, Instant};

use wmr_plant::stats::Latency;

use crate::kernel::KernelProbe;
use crate::plant::LoopProbe;
use crate::raw::RawProbe;

/// Everything measured, per side, for one transport profile.
pub struct Probes {
    pub plant: LoopProbe,
    pub raw: RawProbe,
    pub kernel: Option<KernelProbe>,
}

/// How many ticks, how fast.
#[derive(Debug, Clone, Copy)]
pub struct Pacing {
    pub rate_hz: f64,
    pub warmup: u64,
    pub samples: u64,
}

/// One side's round trips and losses.
#[derive(Debug, Clone, Default)]
pub struct Recorded {
    pub latency: Latency,
    /// Measured ticks whose answer never came (not in the histogram).
    pub lost: u64,
}

impl Recorded {
    fn record(&mut self, rtt: Option<Duration>) {
        match rtt {
            Some(d) => self.latency.record_ns(d.as_nanos() as u64),
            None => self.lost += 1,
        }
    }
}

/// The result of a run of ticks.
#[derive(Debug, Clone, Default)]
pub struct Measured {
    pub plant: Recorded,
    pub raw: Recorded,
    pub kernel: Recorded,
    /// CPU use of the controller process over the recorded ticks [% of one core].
    pub controller_cpu_pct: Option<f64>,
    /// Wall time of the recorded ticks [s].
    pub wall_s: f64,
}

/// CPU time (user + system) of a process so far [s], from /proc/PID/stat.
fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the ")" closing the command name: state is field 3, utime 14, stime 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    Some((utime + stime) / hz.max(1.0))
}

/// Runs `pacing.warmup + pacing.samples` ticks over every set of probes (one per transport
/// profile: each tick measures every set, starting with a different one each tick);
/// `controllers` are the controllers' pids (same order), where they run on this machine.
pub fn run(
    sets: &mut [Probes],
    pacing: Pacing,
    controllers: &[Option<u32>],
) -> Result<Vec<Measured>, String> {
    let period = Duration::from_secs_f64(1.0 / pacing.rate_hz);
    let n = sets.len();
    let mut m = vec![Measured::default(); n];
    let mut next = Instant::now();
    let mut cpu0 = vec![None; n];
    let mut measured_from = Instant::now();
    for i in 0..pacing.warmup + pacing.samples {
        let recording = i >= pacing.warmup;
        if i == pacing.warmup {
            for (c0, pid) in cpu0.iter_mut().zip(controllers) {
                *c0 = pid.and_then(cpu_seconds).map(|c| (c, Instant::now()));
            }
            measured_from = Instant::now();
        }
        for j in 0..n {
            let k = (j + i as usize) % n;
            let (p, m) = (&mut sets[k], &mut m[k]);
            for part in 0..2 {
                if (part == 0) == (i % 2 == 0) {
                    let rtt = p.plant.tick()?;
                    if recording {
                        m.plant.record(rtt);
                    }
                } else {
                    let rtt = p.raw.tick(i);
                    if recording {
                        m.raw.record(rtt);
                    }
                }
            }
            if let Some(kp) = &mut p.kernel {
                let rtt = kp.tick(i)?;
                if recording {
                    m.kernel.record(Some(rtt));
                }
            }
        }
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else if now - next > period {
            next = now; // fell behind: do not burst to catch up
        }
    }
    let wall_s = measured_from.elapsed().as_secs_f64();
    for ((m, c0), pid) in m.iter_mut().zip(cpu0).zip(controllers) {
        m.wall_s = wall_s;
        m.controller_cpu_pct = c0.and_then(|(c0, t0)| {
            let c1 = pid.and_then(cpu_seconds)?;
            Some(100.0 * (c1 - c0) / t0.elapsed().as_secs_f64())
        });
    }
    Ok(m)
}
