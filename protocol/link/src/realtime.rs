//! Real-time options of a wmr-slip process on Linux, as real-time controllers have them
//! (ros2_control's realtime tools, PREEMPT_RT practice): `SCHED_FIFO` for the threads on
//! the control path, `mlockall` so that no page of the process is ever faulted in or out
//! during a step, CPU affinity, and a pre-faulted stack for the thread that asks for it.
//!
//! In both binaries the control path runs on Zenoh's threads (the subscriber callback steps
//! the controller; the plant's publish/receive), so [`Realtime::apply`] sets the policy and
//! affinity of *every* thread the process has when it is called (after the session is open:
//! Zenoh's runtime threads exist then), and threads created later inherit both (Linux
//! `pthread_create` inherits the scheduling policy and the CPU mask). A thread that should
//! preempt the control path (the controller's watchdog) raises itself above with
//! [`Realtime::raise_current`].
//!
//! Missing privilege (no `CAP_SYS_NICE`, an `RLIMIT_MEMLOCK` too small, a CPU that does not
//! exist) is a warning naming what was not applied, never a failure: the process runs as it
//! would without the option. The kernel's real-time throttling (by default 95 % of each
//! second) stays the safety net against a runaway `SCHED_FIFO` thread.

use serde::{Deserialize, Serialize};
use wmr_params::Params;

/// Real-time options (Linux; `[service.realtime]` of the controller, `--rt-*` of the plant):
/// off by default. Without the privilege (`CAP_SYS_NICE`, `RLIMIT_MEMLOCK`) each refused part
/// is a warning. The controller's watchdog thread runs one priority above (at 10 when the
/// priority is 0).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, clap::Args, Params)]
#[serde(default, deny_unknown_fields)]
pub struct Realtime {
    /// `SCHED_FIFO` priority (1–98) of the process's threads; 0 leaves them at the ordinary
    /// policy.
    #[arg(long = "rt-priority", default_value_t = Realtime::default().priority)]
    #[param(default = 0, unit = "1", range = "[0, 98]")]
    pub priority: u8,
    /// Lock every current and future page in memory (`mlockall`).
    #[arg(long = "rt-mlockall")]
    #[param(default = false)]
    pub mlockall: bool,
    /// CPUs the process's threads may run on (empty: all).
    #[arg(long = "rt-cpus", value_delimiter = ',')]
    #[param(default = Vec::new())]
    pub cpus: Vec<usize>,
    /// Stack pre-faulted on the threads that ask for it (the controller's watchdog) [KiB].
    #[arg(long = "rt-prefault-kib", default_value_t = Realtime::default().prefault_kib)]
    #[param(default = 256, unit = "KiB", range = "[0, 65536]")]
    pub prefault_kib: usize,
}

impl Realtime {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), String> {
        self.check_ranges("").map_err(|e| e.to_string())
    }

    /// Whether any option is on.
    pub fn enabled(&self) -> bool {
        self.priority > 0 || self.mlockall || !self.cpus.is_empty()
    }

    /// Applies the options to the whole process (see the module doc); returns what was
    /// applied, and logs a warning for each part refused.
    pub fn apply(&self) -> Applied {
        let mut applied = Applied::default();
        if self.mlockall {
            // SAFETY: plain syscall with valid flags.
            let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
            if rc == 0 {
                applied.mlockall = true;
            } else {
                tracing::warn!(
                    "realtime: mlockall refused ({}); pages may be faulted during steps",
                    std::io::Error::last_os_error()
                );
            }
        }
        let tids = threads();
        for &tid in &tids {
            if self.priority > 0 {
                match set_fifo(tid, self.priority) {
                    Ok(()) => applied.fifo_threads += 1,
                    Err(e) => applied.refused.push(format!("SCHED_FIFO on {tid}: {e}")),
                }
            }
            if !self.cpus.is_empty() {
                match set_affinity(tid, &self.cpus) {
                    Ok(()) => applied.pinned_threads += 1,
                    Err(e) => applied.refused.push(format!("affinity of {tid}: {e}")),
                }
            }
        }
        applied.threads = tids.len();
        if let Some(first) = applied.refused.first() {
            tracing::warn!(
                refused = applied.refused.len(),
                "realtime: not applied everywhere (first: {first}); the process runs at the ordinary policy where refused"
            );
        }
        if self.enabled() {
            tracing::info!(
                priority = self.priority,
                mlockall = applied.mlockall,
                cpus = ?self.cpus,
                threads = applied.threads,
                fifo = applied.fifo_threads,
                pinned = applied.pinned_threads,
                "realtime options applied"
            );
        }
        applied
    }

    /// Raises the calling thread to `SCHED_FIFO` at the process's priority + `above`
    /// (at most 99), or at `floor` when the options leave the priority at 0. Returns the
    /// priority set, or the error.
    pub fn raise_current(&self, above: u8, floor: u8) -> Result<u8, std::io::Error> {
        let p = if self.priority > 0 {
            (self.priority + above).min(99)
        } else {
            floor
        };
        set_fifo(0, p).map(|()| p)
    }

    /// Touches `prefault_kib` of the calling thread's stack, so that its pages are mapped
    /// (and, under `mlockall`, locked) before the first step needs them.
    pub fn prefault_stack(&self) {
        prefault(self.prefault_kib);
    }
}

#[inline(never)]
fn prefault(kib: usize) {
    const CHUNK: usize = 4096;
    fn touch(left: usize) {
        let mut page = [0u8; CHUNK];
        // Keep the write from being optimised away.
        std::hint::black_box(&mut page);
        if left > 1 {
            touch(left - 1);
        }
    }
    touch(kib.div_ceil(4).max(1));
}

/// What [`Realtime::apply`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Applied {
    /// Threads of the process at the time.
    pub threads: usize,
    /// Threads set to `SCHED_FIFO`.
    pub fifo_threads: usize,
    /// Threads pinned to the CPUs.
    pub pinned_threads: usize,
    /// Whether `mlockall` succeeded.
    pub mlockall: bool,
    /// What was refused, one line each.
    pub refused: Vec<String>,
}

/// The thread ids of this process.
fn threads() -> Vec<i32> {
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return vec![0];
    };
    dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
        .collect()
}

/// `SCHED_FIFO` at `priority` for thread `tid` (0: the calling thread).
fn set_fifo(tid: i32, priority: u8) -> Result<(), std::io::Error> {
    let param = libc::sched_param {
        sched_priority: priority as i32,
    };
    // SAFETY: plain syscall with a valid parameter struct; an unknown tid is an error.
    let rc = unsafe { libc::sched_setscheduler(tid, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Pins thread `tid` to `cpus`.
fn set_affinity(tid: i32, cpus: &[usize]) -> Result<(), std::io::Error> {
    // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET write inside it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        if c >= libc::CPU_SETSIZE as usize {
            return Err(std::io::Error::other(format!("no CPU {c}")));
        }
        // SAFETY: c is below CPU_SETSIZE.
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: valid set of the size passed.
    let rc = unsafe { libc::sched_setaffinity(tid, std::mem::size_of_val(&set), &set) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_by_default_and_checked() {
        let r = Realtime::default();
        assert!(!r.enabled());
        assert_eq!(r.apply().fifo_threads, 0);
        assert!(Realtime {
            priority: 99,
            ..r.clone()
        }
        .validate()
        .is_err());
        r.prefault_stack();
    }

    /// A CPU that does not exist is refused with a warning, not a failure; the threads keep
    /// running. (Whether SCHED_FIFO is granted depends on the machine's privileges: both
    /// outcomes are valid, and counted.)
    #[test]
    fn what_is_refused_is_reported_not_fatal() {
        let handle =
            std::thread::spawn(|| std::thread::sleep(std::time::Duration::from_millis(200)));
        let r = Realtime {
            cpus: vec![100_000],
            ..Realtime::default()
        };
        let a = r.apply();
        assert!(a.threads >= 2, "{a:?}");
        assert_eq!(a.pinned_threads, 0);
        assert_eq!(a.refused.len(), a.threads, "{a:?}");
        handle.join().unwrap();
    }
}
