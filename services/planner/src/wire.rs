//! The planner's reference on the wire: a [`wmr_model::Reference`] as the protocol's
//! [`ReferenceSample`] (every publisher of references — `wmr-planner`, `wmr-calibrate` — uses
//! this one mapping).

use wmr_model::Reference;
use wmr_protocol::ReferenceSample;

/// The reference `r` as the wire message with sequence number `seq`.
pub fn reference_sample(seq: u64, r: &Reference) -> ReferenceSample {
    ReferenceSample {
        seq,
        t_ns: r.t_ns,
        x_r: r.x_r,
        y_r: r.y_r,
        theta_r: r.theta_r,
        v_r: r.v_r,
        w_r: r.w_r,
        v_r_dot: r.v_r_dot,
        w_r_dot: r.w_r_dot,
    }
}
