//! The loop side: this process plays the robot base. It runs the scenario's simulated robot
//! and speaks to the controller through the plant's own endpoints (`wmr_plant::link::PlantLink`:
//! sensor sample and truth out, validated torque commands in), exactly as `wmr-plant` does.
//! Only an `Answer` to the awaited sample counts as its reply (`wmr_plant::lockstep::judge`).

use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use wmr_plant::link::{Arrival, PlantLink};
use wmr_plant::lockstep::{judge, Verdict};
use wmr_plant::wire::{plant_truth, sensor_sample};
use wmr_protocol::SensorSample;
use wmr_sim::Simulation;

/// How often the first sample is sent again while the loop closes.
const PRIME_RETRY: Duration = Duration::from_millis(20);

/// The simulated base and its link to the controller.
pub struct LoopProbe {
    sim: Simulation,
    link: PlantLink,
    /// The commands `link` accepted.
    commands: Receiver<Arrival>,
    /// Torque held when an answer is lost (zero-order hold) [N·m].
    tau: [f64; 2],
    timeout: Duration,
}

impl LoopProbe {
    /// A base running `sim` over `link` (which feeds `commands`); an answer later than
    /// `timeout` counts as lost.
    pub fn new(
        sim: Simulation,
        link: PlantLink,
        commands: Receiver<Arrival>,
        timeout: Duration,
    ) -> LoopProbe {
        LoopProbe {
            sim,
            link,
            commands,
            tau: [0.0; 2],
            timeout,
        }
    }

    /// The answer to sample `s` (torque, arrival), or None after `within`.
    fn answer(
        &mut self,
        s: &SensorSample,
        within: Duration,
    ) -> Result<Option<([f64; 2], Instant)>, String> {
        let until = Instant::now() + within;
        loop {
            let left = until.saturating_duration_since(Instant::now());
            let Ok(a) = self.commands.recv_timeout(left) else {
                return Ok(None);
            };
            match judge(&a.cmd, s.seq, s.t_ns) {
                Verdict::Apply(tau) => return Ok(Some((tau, a.at))),
                Verdict::Refused => {
                    return Err(format!("the controller refused sample {}", s.seq));
                }
                // A late answer, a watchdog or shutdown stop: not ours.
                Verdict::Ignore => {}
            }
        }
    }

    /// Closes the loop before measuring: sends the first sample (again every 20 ms) until its
    /// answer arrives, so that this session's declarations have reached the controller.
    pub fn prime(&mut self, within: Duration) -> Result<(), String> {
        let step = self.sim.sample();
        let s = sensor_sample(step.k, &step.measurement);
        self.link
            .publish_step(&s, &plant_truth(step.k, &step.truth));
        let until = Instant::now() + within;
        loop {
            if let Some((tau, _)) = self.answer(&s, PRIME_RETRY)? {
                self.tau = tau;
                self.sim.apply(tau);
                return Ok(());
            }
            if Instant::now() >= until {
                return Err(format!(
                    "no answer to the first sensor sample within {} s",
                    within.as_secs_f64()
                ));
            }
            self.link.publish_sample(&s);
        }
    }

    /// One period: publishes the sample, waits for its answer and applies it (the last torque
    /// again if it is lost). Returns the round trip, None if lost.
    pub fn tick(&mut self) -> Result<Option<Duration>, String> {
        let step = self.sim.sample();
        let s = sensor_sample(step.k, &step.measurement);
        let sent = self
            .link
            .publish_step(&s, &plant_truth(step.k, &step.truth));
        let answer = self.answer(&s, self.timeout)?;
        if let Some((tau, _)) = answer {
            self.tau = tau;
        }
        self.sim.apply(self.tau);
        Ok(answer.map(|(_, at)| at.saturating_duration_since(sent)))
    }
}
