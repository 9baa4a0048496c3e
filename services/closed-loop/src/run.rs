//! The diagram run in one process: plant → controller ← planner, period by period, judged by
//! the evaluator. This is what `wmr-eval` runs and what a run across processes (lockstep) must
//! reproduce bit for bit.
//!
//! The controller sees what the plant's link delivers (`PlantStep::sent`, `[plant.link]`):
//! when a sample arrives it is stepped with it and the reference at the sample's own time
//! stamp (as the controller service does); when none arrives (lost, or not yet due under
//! latency) it is not called and the plant holds the last torque. The evaluator records every
//! period against the reference of the period's true time, with the last slip estimate.
//!
//! The command is the controller's torque, or in output mode `velocity` its wheel speeds
//! ω_d, which the plant's velocity base turns into a torque with its own loop
//! (`Simulation::apply_command`); a lost sample holds the last command either way.

use crate::evaluate::{EvalSummary, Evaluator};
use crate::scenario::{Output, Scenario};
use wmr_control::{Controller, ControllerKind};
use wmr_planner::Planner;
use wmr_sim::Simulation;

/// The name a run of `s` with `kind` is reported under: the kind in torque mode,
/// `<kind>+velocity` in velocity mode, `open-loop` for the `diff_drive_controller` baseline.
pub fn run_label(s: &Scenario, kind: ControllerKind) -> String {
    match s.output() {
        Output::Torque => kind.name().to_string(),
        Output::Velocity => format!("{}+velocity", kind.name()),
        Output::OpenLoop => "open-loop".to_string(),
    }
}

/// An evaluator for a run of `s` with controller `kind`.
pub fn evaluator(s: &Scenario, kind: ControllerKind) -> Evaluator {
    Evaluator::new(
        &s.name,
        &run_label(s, kind),
        &s.plant.sensors.profile,
        s.eval_from_s,
        s.plant.slip.change_times(),
        s.plant.steps() as usize,
    )
}

/// Run a scenario closed loop in one process with the controller `kind`; returns the summary
/// and the evaluator (time series, torques).
pub fn run_closed_loop(s: &Scenario, kind: ControllerKind) -> (EvalSummary, Evaluator) {
    let start = std::time::Instant::now();
    let mut sim = Simulation::new(&s.plant).expect("plant was validated at load");
    let planner = Planner::new(s.planner.clone());
    let mut ctrl = Controller::new(&s.controller_config(kind))
        .expect("controller config was validated at load");
    let mut eval = evaluator(s, kind);
    let velocity = s.output() != Output::Torque;
    let mut command = [0.0; 2];
    let mut i_hat = [0.0; 2];
    while !sim.is_done() && !eval.diverged() {
        let step = sim.sample();
        if let Some(m) = &step.sent {
            let out = ctrl.step(m, &planner.reference_at(m.t_ns));
            command = if velocity { out.omega_d } else { out.tau };
            i_hat = out.i_hat;
        }
        sim.apply_command(command);
        let row = *sim
            .trace()
            .rows()
            .last()
            .expect("apply recorded the period");
        let reference = planner.reference_at(step.truth.t_ns);
        eval.record(row, reference, kind.has_observer().then_some(i_hat));
    }
    if sim.diverged() {
        eval.mark_plant_diverged();
    }
    let summary = eval.summary(sim.saturated_steps(), start.elapsed().as_secs_f64());
    (summary, eval)
}
