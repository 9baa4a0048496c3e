//! The encoder-scale stage: each encoder speed multiplied by its calibrated scale (effective
//! rolling radius / `robot.r`, measured by `wmr-calibrate`) before any other stage reads it.

use wmr_model::Measurement;

/// `m` with its encoder speeds [rad/s] scaled by `scale` [s_l, s_r] [1].
pub fn scaled(scale: [f64; 2], m: &Measurement) -> Measurement {
    let mut out = *m;
    if scale != [1.0, 1.0] {
        out.omega_l *= scale[0];
        out.omega_r *= scale[1];
    }
    out
}
