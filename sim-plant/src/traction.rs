//! The traction model: a rigid chassis in the plane on two tyres and a frictionless caster,
//! with wheel spin dynamics, so that slip emerges from the floor instead of a schedule.
//!
//! **State** [x, y, θ, u, v_y, w, ω_l, ω_r]: pose of the axle midpoint P [m, m, rad], its
//! velocity in the robot frame (u forward, v_y to the left) [m/s], yaw rate w [rad/s], wheel
//! spin speeds ω_k [rad/s] (what the encoders measure).
//!
//! **Chassis** (Newton–Euler about P in the robot frame): the whole rigid body (platform,
//! wheels as masses at ±b, payload) has mass m, centre of mass a = (m_c + m_p) d/m ahead of
//! P and yaw inertia I_P about P (`RobotParams::inertia` plus the payload's m_p d² + I_p):
//!
//! m (u̇ − v_y w − a w²) = ΣF_x,
//! m (v̇_y + u w) + m a ẇ = ΣF_y,
//! m a (v̇_y + u w) + I_P ẇ = b (F_x,r − F_x,l),
//!
//! ẋ = u cos θ − v_y sin θ, ẏ = u sin θ + v_y cos θ, θ̇ = w. The caster is frictionless (no
//! horizontal force); motor torques react on the chassis about the axle (no yaw moment).
//!
//! **Wheels**: I_w ω̇_k = τ_k − τ_d,k − r_k F_x,k − c_b ω_k (c_b: `bearing_damping`, 0 by
//! default), wheel centres at (0, ±b), ground velocity (u ∓ b w, v_y) (left +b). Tyre forces
//! from [`crate::tyre`] with D = μ F_z, μ from the [`crate::floor`] map at the wheel centre.
//!
//! **Normal loads** from the static balance (no load transfer): the caster `caster_x` ahead
//! of the axle carries m g a/caster_x, each wheel F_z = m g (1 − a/caster_x)/2 (37.8 N for the
//! paper's robot with caster_x 0.7 m, the MuJoCo plant's geometry).
//!
//! **Rolling radius**: wheel k rolls on r_k = r s_k, s_k the `[plant.wheels]` radius scale
//! (default 1; [`crate::wheels`]): r_k replaces r in the tyre slip and the wheel equation.
//!
//! **Slip outputs**: v_k = u ∓ b w (wheel-centre ground speed along the heading), η_k = v_k/r
//! (nominal r), true slip i_k = [`slip_ratio`](ω_k, v_k/r_k) (relative to the true radius):
//! 1 − η/ω when |ω| ≥ |η| (traction), ω/η − 1
//! otherwise (a braking skid, −1 locked), 0 at standstill, clamped to [−1, 1]. Driving
//! forwards it is (r ω − v)/max(|r ω|, |v|), the protocol's formula; it keeps its sign meaning
//! when reversing (the MuJoCo plant's definition). v_lat = v_y.
//!
//! **Integration**: the tyre makes the velocity dynamics stiff. Linearised, the wheel's slip
//! relaxes at λ ≈ −r² B C D/(I_w V), V = max(|r ω|, |v|, v_ε): for the paper's robot on
//! μ 0.8 that is −450 s⁻¹ at 2 m/s, −1.8·10⁴ s⁻¹ at 0.05 m/s and −9·10⁴ s⁻¹ at standstill
//! (V = v_ε); the lateral mode is about −2 B C D/(m V), −4.8·10² s⁻¹ at 0.2 m/s. An explicit
//! scheme would need h < 2.8/|λ| ≈ 30 µs at standstill. Each substep is therefore one step
//! of ROS2, the two-stage L-stable linearly implicit Rosenbrock method of Verwer, Spee, Blom
//! & Hundsdorfer (SIAM J. Sci. Comput. 20(4), 1999), γ = 1 + 1/√2:
//! (I − γhJ) k₁ = f(t, y) + γh f_t, (I − γhJ) k₂ = f(t + h, y + h k₁) − 2k₁ − γh f_t,
//! y ← y + h(3k₁ + k₂)/2. It is second order for any J (a W-method), and L-stable with the
//! exact one: the stiff modes are damped at every speed and step, never amplified. J is the
//! 5×5 velocity block of ∂f/∂y by forward differences, every substep (the pose rows then
//! reduce to Heun's method; μ and the normal loads are held over a substep). The default is
//! 4 substeps per 1 ms period (`plant_substeps` raises it); no allocation per step.

use crate::floor::Floor;
use crate::tyre::{Tyre, TyreParams};
use nalgebra::{Matrix5, Vector5};
use wmr_model::RobotParams;

/// Gravitational acceleration [m/s²] (the MuJoCo plant's).
pub const GRAVITY: f64 = 9.81;

/// Traction-model state [x [m], y [m], θ [rad], u [m/s], v_y [m/s], w [rad/s], ω_l [rad/s],
/// ω_r [rad/s]].
pub type TractionState = [f64; 8];

/// The bounded two-sign slip ratio i [1] of spin speed ω and ground-referred speed η [rad/s]:
/// the one definition, shared with the controller and the MuJoCo plant.
pub use wmr_model::slip_ratio;

/// Default number of substeps per period in the traction model.
pub const MIN_SUBSTEPS: u32 = 4;

/// The rigid body's constants derived from the robot (and payload).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Total mass m [kg].
    pub m: f64,
    /// m a: mass times the centre of mass's distance ahead of the axle [kg·m].
    pub ma: f64,
    /// Yaw inertia about the axle midpoint I_P [kg·m²].
    pub i_p: f64,
    /// Normal load of each wheel F_z [N].
    pub fz: f64,
    /// Normal load of the caster [N].
    pub f_caster: f64,
    /// 1/(m I_P − (m a)²) [1/(kg²·m²)].
    det_inv: f64,
}

impl Body {
    /// The body of a robot (payload already added to m_c, I_c) with the caster at caster_x [m].
    pub fn new(p: &RobotParams, caster_x: f64) -> Self {
        let m = p.mass();
        let ma = p.m_c * p.d;
        let i_p = p.inertia();
        let f_caster = m * GRAVITY * (ma / m) / caster_x;
        Self {
            m,
            ma,
            i_p,
            fz: 0.5 * (m * GRAVITY - f_caster),
            f_caster,
            det_inv: 1.0 / (m * i_p - ma * ma),
        }
    }
}

/// The traction model of one robot on one floor.
#[derive(Clone, Debug)]
pub struct Traction {
    /// Robot parameters (with the payload once it is on).
    pub p: RobotParams,
    /// Tyre and contact parameters.
    pub params: TyreParams,
    /// The tyre's curves.
    pub tyre: Tyre,
    /// Rigid-body constants.
    pub body: Body,
    /// The floor map.
    pub floor: Floor,
    /// Rolling radius of [left, right] over the nominal r [1] ([`crate::wheels`]).
    pub radius_scale: [f64; 2],
}

impl Traction {
    /// The model of a robot, tyre and floor (all validated). Panics on a caster behind the
    /// centre of mass (rejected by the spec's validation).
    pub fn new(p: RobotParams, params: TyreParams, floor: Floor) -> Self {
        let body = Body::new(&p, params.caster_x);
        Self {
            p,
            params,
            tyre: Tyre::new(&params),
            body,
            floor,
            radius_scale: [1.0, 1.0],
        }
    }

    /// The same model with wheels rolling on r·s_k ([`crate::wheels`]).
    pub fn with_radius_scale(mut self, scale: [f64; 2]) -> Self {
        self.radius_scale = scale;
        self
    }

    /// The true rolling radii [r_l, r_r] [m].
    pub fn rolling_radii(&self) -> [f64; 2] {
        [
            self.p.r * self.radius_scale[0],
            self.p.r * self.radius_scale[1],
        ]
    }

    /// Change the robot's parameters (a payload), keeping tyre and floor.
    pub fn set_robot(&mut self, p: RobotParams) {
        self.p = p;
        self.body = Body::new(&p, self.params.caster_x);
    }

    /// State rolling without slip (on the true radii) at speed v [m/s] and yaw rate w
    /// [rad/s] from a pose.
    pub fn rolling(&self, x: f64, y: f64, theta: f64, v: f64, w: f64) -> TractionState {
        let eta = self.p.wheel_speeds(v, w);
        let s = self.radius_scale;
        [x, y, theta, v, 0.0, w, eta.x / s[0], eta.y / s[1]]
    }

    /// World positions [[x, y]; 2] [m] of the wheel centres [left, right].
    pub fn wheel_positions(&self, s: &TractionState) -> [[f64; 2]; 2] {
        let (sn, cs) = s[2].sin_cos();
        let b = self.p.b;
        [
            [s[0] - b * sn, s[1] + b * cs],
            [s[0] + b * sn, s[1] - b * cs],
        ]
    }

    /// Friction coefficient under [left, right] [1].
    pub fn mu_under(&self, s: &TractionState) -> [f64; 2] {
        let w = self.wheel_positions(s);
        [
            self.floor.mu_at(w[0][0], w[0][1]),
            self.floor.mu_at(w[1][0], w[1][1]),
        ]
    }

    /// Wheel-centre ground speeds along the heading [v_l, v_r] [m/s].
    pub fn ground_speeds(&self, s: &TractionState) -> [f64; 2] {
        [s[3] - self.p.b * s[5], s[3] + self.p.b * s[5]]
    }

    /// True slip ratios [i_l, i_r] [1] relative to the true rolling radii (module doc,
    /// [`slip_ratio`]), in [−1, 1].
    pub fn true_slip(&self, s: &TractionState) -> [f64; 2] {
        let v = self.ground_speeds(s);
        let r = self.rolling_radii();
        [slip_ratio(s[6], v[0] / r[0]), slip_ratio(s[7], v[1] / r[1])]
    }

    /// The slips [[s_x, s_y]; 2] [1] the tyres see (module doc of [`crate::tyre`]).
    pub fn tyre_slips(&self, s: &TractionState) -> [[f64; 2]; 2] {
        let v = self.ground_speeds(s);
        let r = self.rolling_radii();
        let f = |k: usize| {
            let rw = r[k] * s[6 + k];
            let vref = rw.abs().max(v[k].abs()).max(self.params.speed_floor);
            [(rw - v[k]) / vref, -s[4] / vref]
        };
        [f(0), f(1)]
    }

    /// Ground forces on the wheels [[F_x, F_y]; 2] [N], robot frame, under friction μ.
    #[inline]
    pub fn wheel_forces(&self, s: &TractionState, mu: [f64; 2]) -> [[f64; 2]; 2] {
        let sl = self.tyre_slips(s);
        [
            self.tyre.force(sl[0][0], sl[0][1], mu[0] * self.body.fz),
            self.tyre.force(sl[1][0], sl[1][1], mu[1] * self.body.fz),
        ]
    }

    /// ẏ under the net wheel torques τ − τ_d [N·m] and friction μ.
    pub fn deriv(&self, s: &TractionState, tau: [f64; 2], mu: [f64; 2]) -> TractionState {
        let [_, _, th, u, v, w, wl, wr] = *s;
        let (sn, cs) = th.sin_cos();
        let f = self.wheel_forces(s, mu);
        let bd = &self.body;
        let b = self.p.b;
        let gx = f[0][0] + f[1][0] + bd.m * v * w + bd.ma * w * w;
        let gy = f[0][1] + f[1][1] - bd.m * u * w;
        let gz = b * (f[1][0] - f[0][0]) - bd.ma * u * w;
        let v_dot = bd.det_inv * (bd.i_p * gy - bd.ma * gz);
        let w_dot = bd.det_inv * (bd.m * gz - bd.ma * gy);
        let (r, iw, cb) = (
            self.rolling_radii(),
            self.p.i_w,
            self.params.bearing_damping,
        );
        [
            u * cs - v * sn,
            u * sn + v * cs,
            w,
            gx / bd.m,
            v_dot,
            w_dot,
            (tau[0] - r[0] * f[0][0] - cb * wl) / iw,
            (tau[1] - r[1] * f[1][0] - cb * wr) / iw,
        ]
    }

    /// One ROS2 step of length h [s] (module doc): net torques τ − τ_d at t and at t + h
    /// [N·m], and d(τ − τ_d)/dt [N·m/s] (the f_t term). μ is the floor under the wheels at y.
    pub fn ros2(
        &self,
        s: &TractionState,
        h: f64,
        tau_t0: [f64; 2],
        tau_t1: [f64; 2],
        tau_rate: [f64; 2],
    ) -> TractionState {
        const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;
        let mu = self.mu_under(s);
        let f0 = self.deriv(s, tau_t0, mu);
        let mut jac = Matrix5::<f64>::zeros();
        for j in 0..5 {
            let mut sp = *s;
            let eps = 1e-7 * (1.0 + s[3 + j].abs());
            sp[3 + j] += eps;
            let fj = self.deriv(&sp, tau_t0, mu);
            for i in 0..5 {
                jac[(i, j)] = (fj[3 + i] - f0[3 + i]) / eps;
            }
        }
        let a = Matrix5::identity() - jac * (GAMMA * h);
        let lu = a.lu();
        let ft = |k: usize| GAMMA * h * tau_rate[k] / self.p.i_w;
        let rhs1 = Vector5::new(f0[3], f0[4], f0[5], f0[6] + ft(0), f0[7] + ft(1));
        let k1v = lu.solve(&rhs1).unwrap_or(rhs1);
        let mut k1 = f0;
        for i in 0..5 {
            k1[3 + i] = k1v[i];
        }
        let mut y1 = *s;
        for i in 0..8 {
            y1[i] += h * k1[i];
        }
        let f1 = self.deriv(&y1, tau_t1, mu);
        let rhs2 = Vector5::new(
            f1[3] - 2.0 * k1[3],
            f1[4] - 2.0 * k1[4],
            f1[5] - 2.0 * k1[5],
            f1[6] - 2.0 * k1[6] - ft(0),
            f1[7] - 2.0 * k1[7] - ft(1),
        );
        let k2v = lu.solve(&rhs2).unwrap_or(rhs2);
        let mut out = *s;
        for i in 0..8 {
            let k2 = if i < 3 {
                f1[i] - 2.0 * k1[i]
            } else {
                k2v[i - 3]
            };
            out[i] += h * (1.5 * k1[i] + 0.5 * k2);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slip_ratio_has_both_signs_in_both_directions() {
        assert!((slip_ratio(10.0, 7.0) - 0.3).abs() < 1e-15);
        assert!((slip_ratio(7.0, 10.0) + 0.3).abs() < 1e-15, "braking skid");
        assert!(
            (slip_ratio(-10.0, -7.0) - 0.3).abs() < 1e-15,
            "reversing, traction"
        );
        assert_eq!(slip_ratio(0.0, 5.0), -1.0, "locked");
        assert_eq!(slip_ratio(5.0, 0.0), 1.0, "spinning on the spot");
        assert_eq!(slip_ratio(0.0, 0.0), 0.0);
        // Forwards it is the protocol's (r ω − v)/max(|r ω|, |v|).
        for &(w, e) in &[(12.0, 9.0), (9.0, 12.0), (3.0, 0.5)] {
            let f: f64 = (w - e) / f64::max(w, e);
            assert!((slip_ratio(w, e) - f).abs() < 1e-15);
        }
    }
}
