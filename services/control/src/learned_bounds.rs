//! Bounds a restored checkpoint ([`Learned`]) must satisfy before
//! [`Controller::load_learned`](crate::Controller::load_learned) takes it.
//!
//! A checkpoint is a file on disk: it may be torn, hand-edited, written by another
//! configuration or hostile. Before this check a checkpoint with FWNN weights of 1e300 was
//! restored as is and a slip prior of 5 was accepted. Every number must now be finite and
//! inside the box the running controller could itself have produced, derived from the
//! configuration:
//!
//! | field | bound | why |
//! |---|---|---|
//! | shape | `rules` = `fwnn.rules`, `inputs` = 8, every row of that length | the configured network |
//! | Ŵ (`w`) | \|w\| ≤ `fwnn.w_max` | the adaptation's projection box |
//! | â (`a`, dilations; width 1/â) | min(`a_min`, `a0`) ≤ â ≤ max(`a_max`, `a0`) | projection box, or the initial value before the first adaptation |
//! | b̂ (`b`, centres) | \|b̂\| ≤ max(`b_max`, `spread`) | projection box, or the initial spread |
//! | `input_scale` | > 0 and within a factor [`SCALE_RATIO_MAX`] of the configured scale | the scale the weights were learned on; never 0 or subnormal (x/scale would overflow) |
//! | ASMC K̂ (`asmc_k_hat`) | 0 ≤ K̂ ≤ max(`asmc.k_max`, `asmc.k0`) | projection box, or the initial gain |
//! | slip prior (`slip`) | î ∈ (−1, 1) | a slip ratio (`wmr_protocol::check_slip` semantics) |
//! | integral prior (`e_i`) | \|e_I\| ≤ `robust.e_i_max` | the anti-windup clamp |
//! | `t_ns` | ≤ [`T_NS_MAX`] | a sample clock older than 292 years is corruption |
//!
//! Box bounds allow a relative slack of [`BOX_SLACK`] (rounding in a JSON round trip is
//! exact with `float_roundtrip`, so this only forgives a decimal bound in a hand-written
//! file). A checkpoint written under another configuration whose boxes are narrower is refused
//! (the controller then starts cold, which is always safe). The error names the field, its
//! index and value, and the bound it broke.

use crate::checkpoint::{FwnnWeights, Learned};
use crate::config::{ConfigError, ControllerConfig};
use crate::fwnn::{MAX_RULES, N_IN};

/// Relative slack on every box bound [1].
pub const BOX_SLACK: f64 = 1e-9;
/// Largest ratio between a checkpoint's `input_scale` and the configured one, either way [1].
pub const SCALE_RATIO_MAX: f64 = 1e3;
/// Latest plausible checkpoint time [ns] (`i64::MAX`: 292 years of sample clock).
pub const T_NS_MAX: u64 = i64::MAX as u64;

fn refuse(field: &str, value: f64, why: &str) -> ConfigError {
    ConfigError::Shape(format!("checkpoint field {field} = {value:e}: {why}"))
}

fn finite(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(refuse(field, v, "not finite"))
    }
}

/// `v` finite and in [lo, hi] (each widened by [`BOX_SLACK`]); `what` names the bound.
fn within(field: &str, v: f64, lo: f64, hi: f64, what: &str) -> Result<(), ConfigError> {
    finite(field, v)?;
    let lo_s = lo - BOX_SLACK * lo.abs();
    let hi_s = hi + BOX_SLACK * hi.abs();
    if v < lo_s || v > hi_s {
        return Err(refuse(
            field,
            v,
            &format!("outside [{lo:e}, {hi:e}] ({what})"),
        ));
    }
    Ok(())
}

/// A slip ratio: finite and in the open interval (−1, 1), as `wmr_protocol::check_slip`
/// (reimplemented: the control core does not depend on the protocol crate).
pub fn check_slip_ratio(field: &str, v: f64) -> Result<(), ConfigError> {
    finite(field, v)?;
    if !(v > -1.0 && v < 1.0) {
        return Err(refuse(field, v, "a slip ratio must be in (-1, 1)"));
    }
    Ok(())
}

fn shape(field: &str, got: usize, want: usize) -> Result<(), ConfigError> {
    if got == want {
        Ok(())
    } else {
        Err(ConfigError::Shape(format!(
            "checkpoint field {field} has {got} entries, the configured network {want}"
        )))
    }
}

/// Checks the FWNN part against the configured network.
fn check_fwnn(f: &FwnnWeights, cfg: &ControllerConfig) -> Result<(), ConfigError> {
    let c = &cfg.fwnn;
    let n = c.rules.clamp(1, MAX_RULES);
    shape("rules", f.rules, n)?;
    shape("inputs", f.inputs, N_IN)?;
    shape("w", f.w.len(), n)?;
    shape("a", f.a.len(), n)?;
    shape("b", f.b.len(), n)?;
    shape("input_scale", f.input_scale.len(), N_IN)?;
    for (j, (ra, rb)) in f.a.iter().zip(&f.b).enumerate() {
        shape(&format!("a[{j}]"), ra.len(), N_IN)?;
        shape(&format!("b[{j}]"), rb.len(), N_IN)?;
    }
    for (j, row) in f.w.iter().enumerate() {
        for (k, &v) in row.iter().enumerate() {
            within(&format!("w[{j}][{k}]"), v, -c.w_max, c.w_max, "fwnn.w_max")?;
        }
    }
    let (a_lo, a_hi) = (c.a_min.min(c.a0), c.a_max.max(c.a0));
    let b_max = c.b_max.max(c.spread);
    for j in 0..n {
        for i in 0..N_IN {
            let a = f.a[j][i];
            within(
                &format!("a[{j}][{i}]"),
                a,
                a_lo,
                a_hi,
                "fwnn.a_min, a_max, a0",
            )?;
            let b = f.b[j][i];
            within(
                &format!("b[{j}][{i}]"),
                b,
                -b_max,
                b_max,
                "fwnn.b_max, spread",
            )?;
        }
    }
    let s = c.input_scale;
    let configured = [s[0], s[0], s[1], s[1], s[2], s[2], s[3], s[3]];
    for (i, (&v, &want)) in f.input_scale.iter().zip(&configured).enumerate() {
        within(
            &format!("input_scale[{i}]"),
            v,
            want / SCALE_RATIO_MAX,
            want * SCALE_RATIO_MAX,
            "configured fwnn.input_scale within the factor SCALE_RATIO_MAX",
        )?;
    }
    Ok(())
}

/// Checks every field of `l` against the bounds of `cfg` (module doc); `Err` names the first
/// field that broke one, with its value.
pub fn check_learned(l: &Learned, cfg: &ControllerConfig) -> Result<(), ConfigError> {
    if let Some(f) = &l.fwnn {
        check_fwnn(f, cfg)?;
    }
    if let Some(k) = l.asmc_k_hat {
        let k_hi = cfg.asmc.k_max.max(cfg.asmc.k0);
        for (i, &v) in k.iter().enumerate() {
            within(&format!("asmc_k_hat[{i}]"), v, 0.0, k_hi, "asmc.k_max, k0")?;
        }
    }
    if let Some(p) = l.slip {
        for (i, &v) in p.iter().enumerate() {
            check_slip_ratio(&format!("slip[{i}]"), v)?;
        }
    }
    if let Some(e) = l.e_i {
        let e_max = cfg.robust.e_i_max;
        for (i, &v) in e.iter().enumerate() {
            within(&format!("e_i[{i}]"), v, -e_max, e_max, "robust.e_i_max")?;
        }
    }
    if let Some(t) = l.t_ns {
        if t > T_NS_MAX {
            return Err(ConfigError::Shape(format!(
                "checkpoint field t_ns = {t}: later than {T_NS_MAX} ns (292 years)"
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Controller;

    fn cfg() -> ControllerConfig {
        ControllerConfig::default()
    }

    /// The checkpoint of a fresh FWNN controller, with priors.
    fn good() -> Learned {
        let mut l = Controller::new(&cfg()).unwrap().learned().unwrap();
        l.slip = Some([0.2, -0.3]);
        l.e_i = Some([0.01, -0.02]);
        l.t_ns = Some(9_000_000_000);
        l
    }

    fn fw(l: &mut Learned) -> &mut FwnnWeights {
        l.fwnn.as_mut().unwrap()
    }

    fn err(l: &Learned) -> String {
        check_learned(l, &cfg()).unwrap_err().to_string()
    }

    #[test]
    fn a_fresh_checkpoint_and_the_box_edges_pass() {
        assert!(check_learned(&good(), &cfg()).is_ok());
        let c = cfg().fwnn;
        let mut l = good();
        let f = l.fwnn.as_mut().unwrap();
        f.w[0] = [c.w_max, -c.w_max];
        f.a[1][3] = c.a_min;
        f.a[2][3] = c.a_max;
        f.b[0][0] = -c.b_max;
        l.slip = Some([0.999_999, -0.999_999]);
        l.e_i = Some([cfg().robust.e_i_max, -cfg().robust.e_i_max]);
        l.t_ns = Some(T_NS_MAX);
        assert!(check_learned(&l, &cfg()).is_ok());
        // An ASMC checkpoint and an FWNN-only one of the earlier format (no priors).
        let asmc = Learned {
            asmc_k_hat: Some([0.0, cfg().asmc.k_max]),
            ..Default::default()
        };
        assert!(check_learned(&asmc, &cfg()).is_ok());
        let old = Learned {
            fwnn: good().fwnn,
            ..Default::default()
        };
        assert!(check_learned(&old, &cfg()).is_ok());
    }

    #[test]
    fn every_bound_refuses_and_names_field_and_value() {
        let c = cfg();
        let edit = |f: &dyn Fn(&mut Learned)| {
            let mut l = good();
            f(&mut l);
            err(&l)
        };
        let e = edit(&|l| fw(l).w[3][1] = 1e300);
        assert!(e.contains("w[3][1]") && e.contains("1e300"), "{e}");
        let e = edit(&|l| fw(l).w[0][0] = c.fwnn.w_max * 1.001);
        assert!(e.contains("w[0][0]") && e.contains("w_max"), "{e}");
        let e = edit(&|l| fw(l).w[0][0] = f64::NAN);
        assert!(e.contains("w[0][0]") && e.contains("not finite"), "{e}");
        let e = edit(&|l| fw(l).a[1][2] = 0.0);
        assert!(e.contains("a[1][2]"), "{e}");
        let e = edit(&|l| fw(l).a[1][2] = -0.7);
        assert!(e.contains("a[1][2]"), "{e}");
        let e = edit(&|l| fw(l).a[0][0] = f64::INFINITY);
        assert!(e.contains("a[0][0]") && e.contains("not finite"), "{e}");
        let e = edit(&|l| fw(l).b[4][7] = -3.01);
        assert!(e.contains("b[4][7]") && e.contains("-3.01"), "{e}");
        let e = edit(&|l| fw(l).input_scale[5] = 0.0);
        assert!(e.contains("input_scale[5]"), "{e}");
        let e = edit(&|l| fw(l).input_scale[0] = 1e-300);
        assert!(e.contains("input_scale[0]"), "{e}");
        let e = edit(&|l| fw(l).input_scale[0] = -0.01);
        assert!(e.contains("input_scale[0]"), "{e}");
        let e = edit(&|l| fw(l).rules = 7);
        assert!(e.contains("rules") && e.contains('7'), "{e}");
        let e = edit(&|l| fw(l).inputs = 9);
        assert!(e.contains("inputs"), "{e}");
        let e = edit(&|l| {
            fw(l).w.pop();
        });
        assert!(e.contains("field w has 4"), "{e}");
        let e = edit(&|l| fw(l).a[2].push(0.5));
        assert!(e.contains("a[2] has 9"), "{e}");
        let e = edit(&|l| {
            fw(l).input_scale.pop();
        });
        assert!(e.contains("input_scale has 7"), "{e}");
        let e = edit(&|l| l.slip = Some([5.0, 0.0]));
        assert!(e.contains("slip[0]") && e.contains("5e0"), "{e}");
        for bad in [1.0, -1.0, f64::NAN, f64::NEG_INFINITY] {
            let e = edit(&|l| l.slip = Some([0.0, bad]));
            assert!(e.contains("slip[1]"), "{bad}: {e}");
        }
        let e = edit(&|l| l.e_i = Some([0.0, 5.001]));
        assert!(e.contains("e_i[1]") && e.contains("e_i_max"), "{e}");
        let e = edit(&|l| l.e_i = Some([f64::NAN, 0.0]));
        assert!(e.contains("e_i[0]"), "{e}");
        let e = edit(&|l| l.asmc_k_hat = Some([-0.1, 0.0]));
        assert!(e.contains("asmc_k_hat[0]"), "{e}");
        let e = edit(&|l| l.asmc_k_hat = Some([0.0, 1e300]));
        assert!(e.contains("asmc_k_hat[1]") && e.contains("1e300"), "{e}");
        let e = edit(&|l| l.t_ns = Some(u64::MAX));
        assert!(
            e.contains("t_ns") && e.contains(&u64::MAX.to_string()),
            "{e}"
        );
    }

    #[test]
    fn initial_values_outside_the_boxes_are_still_accepted() {
        // A network saved before its first adaptation step holds a0 and ±spread, which the
        // configuration does not force inside the projection boxes.
        let mut c = cfg();
        c.fwnn.a0 = 5.0;
        c.fwnn.spread = 4.0;
        c.asmc.k0 = 6.0;
        let mut l = Controller::new(&c).unwrap().learned().unwrap();
        assert!(check_learned(&l, &c).is_ok());
        l.asmc_k_hat = Some([6.0, 6.0]);
        assert!(check_learned(&l, &c).is_ok());
        // ... and the default configuration refuses that network.
        assert!(check_learned(&l, &cfg()).is_err());
    }
}
