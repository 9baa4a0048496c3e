//! What one control step produced: the command (torques or wheel-speed set-points) and
//! everything the service reports about the step (errors, slip estimate, flags).

/// What one control step produced.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    /// [τ_l, τ_r] [N·m] after saturation.
    pub tau: [f64; 2],
    /// `crate::flags::saturation` bits.
    pub saturated: u32,
    /// Published slip estimate [î_l, î_r] [1] (observer î low-passed with
    /// `observer.report_tau_s`; zero without observer).
    pub i_hat: [f64; 2],
    /// Observer sliding variables [s₁, s₂] [rad].
    pub s_obs: [f64; 2],
    /// `crate::flags::slip` bits (NO_OBSERVER for fwnn / asmc).
    pub slip_flags: u32,
    /// Longitudinal error x_e [m] (estimated pose).
    pub x_e: f64,
    /// Lateral error y_e [m].
    pub y_e: f64,
    /// Heading error θ_e [rad].
    pub theta_e: f64,
    /// Dynamic-loop sliding variable s [rad/s].
    pub s: [f64; 2],
    /// FWNN output û [N·m] (ASMC: its model feedforward).
    pub u_hat: [f64; 2],
    /// The state went non-finite in this step; the controller was reset and τ = 0.
    pub numerical_fault: bool,
    /// Estimated lateral (side-slip) velocity of the axle midpoint, robot frame, + left [m/s].
    pub v_lat_hat: f64,
    /// How far the tracked reference lags the given one along its path [s] (traction
    /// control's time scaling; 0 when it has caught up).
    pub ref_delay_s: f64,
    /// Output mode `velocity`: encoder wheel speed set-points [ω_d,l, ω_d,r] [rad/s]
    /// (zero in mode `torque`).
    pub omega_d: [f64; 2],
    /// Output mode `velocity`: wheels whose ω_d a cap changed
    /// (`velocity_output::LIMITED_LEFT` / `LIMITED_RIGHT`).
    pub wheel_limited: u32,
    /// The kinematic loop's ground-referred wheel speeds η_d [rad/s].
    pub eta_d: [f64; 2],
}
