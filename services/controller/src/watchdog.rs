//! The watchdog thread of the service: every robot's safe stop on time when its samples stop,
//! and the process's own stalls noticed.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::served::Robot;

/// Gives the calling thread (the watchdog) a real-time priority (`SCHED_FIFO` 10) where the
/// process may: on a loaded machine an ordinary thread wakes a millisecond or more late, and
/// the watchdog's stop is then late by as much. It sleeps almost all the time, so it costs the
/// machine nothing. Without the privilege: one warning, and the ordinary priority.
fn raise_priority(rt: &wmr_link::realtime::Realtime) {
    match rt.raise_current(1, 10) {
        Ok(p) => tracing::info!("watchdog thread at SCHED_FIFO priority {p}"),
        Err(e) => tracing::warn!(
            "watchdog thread keeps the ordinary priority (SCHED_FIFO refused: {e}); its stop may be late on a loaded machine"
        ),
    }
    rt.prefault_stack();
}

/// The watchdog thread: runs every robot's [`RobotLoop::on_tick`] at each robot's watchdog
/// deadline (a precise `std::thread::sleep`, not the async runtime's millisecond timer) and
/// at least every control period, and notices when it woke far later than due (the process
/// was frozen or starved).
pub(crate) fn watchdog_thread(
    robots: Vec<Arc<Robot>>,
    period: Duration,
    stall: Duration,
    stop: Arc<AtomicBool>,
    rt: wmr_link::realtime::Realtime,
) -> std::thread::JoinHandle<()> {
    std::thread::Builder::new()
        .name("wmr-watchdog".into())
        .spawn(move || {
            raise_priority(&rt);
            let mut due = Instant::now() + period;
            while !stop.load(Ordering::Relaxed) {
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
                let now = Instant::now();
                let late = now.saturating_duration_since(due);
                if late > stall {
                    for r in &robots {
                        r.on_stall(late);
                    }
                }
                let mut next = now + period;
                for r in &robots {
                    if let Some(d) = r.on_tick(now) {
                        // Just past the deadline, so the check sees it expired.
                        next = next.min(d + Duration::from_micros(20));
                    }
                }
                due = next.max(now + Duration::from_micros(50));
            }
        })
        .expect("spawn the watchdog thread")
}
