//! Computed torque with integral action (PID):
//!   tau = M^(q) [q''_d - K_d q~' - K_p q~ - K_i int(q~)] + C^(q,q') q' + F^ q' + g^(q).
//! Exact model: q~'' + K_d q~' + K_p q~ + K_i int(q~) = 0, stable per joint iff
//! 0 < K_i < K_p K_d (diagonal gains). The integral removes the steady offset that a constant
//! model error (e.g. in g^) leaves under PD computed torque.
//!
//! int(q~) is integrated by explicit Euler over the real elapsed dt of each tick. Anti-windup is
//! by clamping: after each step every component is clamped to [-integral_limit_i,
//! integral_limit_i], so |int_i| <= integral_limit_i always holds (an infinite limit disables
//! it).

use super::{ControlLaw, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN, VecN};

#[derive(Debug, Clone)]
pub struct ComputedTorquePid<const N: usize, const P: usize, M: ArmModel<N, P>> {
    pub model: M,
    pub kp: MatN<N>,
    pub kd: MatN<N>,
    pub ki: MatN<N>,
    /// Per-joint bound on |int(q~)_i| (rad s); must be >= 0.
    pub integral_limit: VecN<N>,
    integral: VecN<N>,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ComputedTorquePid<N, P, M> {
    /// The integral starts at zero.
    pub fn new(model: M, kp: MatN<N>, kd: MatN<N>, ki: MatN<N>, integral_limit: VecN<N>) -> Self {
        Self {
            model,
            kp,
            kd,
            ki,
            integral_limit,
            integral: VecN::zeros(),
        }
    }

    /// The current int(q~) (after clamping).
    pub fn integral(&self) -> &VecN<N> {
        &self.integral
    }

    /// Zero the integrator (e.g. on a law switch).
    pub fn reset_integral(&mut self) {
        self.integral = VecN::zeros();
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for ComputedTorquePid<N, P, M> {
    fn id(&self) -> LawId {
        LawId::ComputedTorquePid
    }
    fn compute(&mut self, x: &LawInput<N>, dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        if dt > 0.0 {
            self.integral += e * dt;
            for i in 0..N {
                let l = self.integral_limit[i];
                self.integral[i] = self.integral[i].clamp(-l, l);
            }
        }
        let v = x.desired.qdd - self.kd * ed - self.kp * e - self.ki * self.integral;
        let tau = self.model.inverse_dynamics(&x.q, &x.qd, &x.qd, &v);
        LawOutput { tau, s: ed }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::{diag, ComputedTorque};
    use crate::model::LewisArm;
    use crate::sim::{simulate, Plant};
    use crate::trajectory::Trajectory;

    const SET_POINT: [f64; 2] = [0.5, -0.3];

    fn hold() -> Trajectory<2> {
        Trajectory::Hold {
            q: VecN::<2>::from(SET_POINT),
        }
    }

    /// Controller model with both masses 30 % too large: a constant gravity-model error at rest.
    fn heavy_model() -> LewisArm {
        let mut m = LewisArm::lecture();
        m.set_theta(&(m.theta() * 1.3));
        m
    }

    fn gains() -> (MatN<2>, MatN<2>, MatN<2>) {
        // Kd = 2 sqrt(Kp) (critical damping of the PD part); Ki = 200 < Kp Kd = 2000.
        (
            diag(&VecN::<2>::repeat(100.0)),
            diag(&VecN::<2>::repeat(20.0)),
            diag(&VecN::<2>::repeat(200.0)),
        )
    }

    /// The true arm at rest at 0; one RK4 step per 1 ms ZOH tick.
    fn plant(tau_limit: VecN<2>) -> Plant<2, 2, LewisArm> {
        Plant::new(LewisArm::lecture(), VecN::zeros(), VecN::zeros(), tau_limit, 1)
    }

    /// Max |q~_i| over t >= from.
    fn max_err_after(plant: &mut Plant<2, 2, LewisArm>, law: &mut dyn ControlLaw<2>, duration: f64, from: f64) -> f64 {
        let mut worst = 0.0f64;
        simulate(plant, law, &hold(), 1000.0, duration, |s, _| {
            if s.t >= from {
                worst = worst.max(s.q_err.amax());
            }
        })
        .unwrap();
        worst
    }

    #[test]
    fn integral_action_removes_gravity_model_offset_that_pd_leaves() {
        let (kp, kd, ki) = gains();
        let mut pd = ComputedTorque {
            model: heavy_model(),
            kp,
            kd,
        };
        let pd_offset = max_err_after(&mut plant(VecN::repeat(f64::INFINITY)), &mut pd, 10.0, 8.0);
        let mut pid = ComputedTorquePid::new(heavy_model(), kp, kd, ki, VecN::repeat(f64::INFINITY));
        let pid_offset = max_err_after(&mut plant(VecN::repeat(f64::INFINITY)), &mut pid, 10.0, 8.0);
        // PD offset at rest: 1.3 M (-Kp q~) + 1.3 g = g  =>  q~ = (0.3/1.3) Kp^-1 M^-1 g, O(1e-2)
        // (to first order: M and g are evaluated at q_d + q~).
        let q = VecN::<2>::from(SET_POINT);
        let truth = LewisArm::lecture();
        let predicted = (kp * truth.mass_matrix(&q))
            .lu()
            .solve(&(truth.gravity(&q) * (0.3 / 1.3)))
            .unwrap();
        assert!(
            (pd_offset / predicted.amax() - 1.0).abs() < 0.1,
            "PD offset {pd_offset} vs predicted {predicted:?}"
        );
        assert!(pd_offset > 1e-3, "PD computed torque offset {pd_offset}");
        assert!(pid_offset < 1e-4, "PID offset {pid_offset}");
        assert!(pd_offset > 100.0 * pid_offset, "PD {pd_offset} vs PID {pid_offset}");
        // At rest the integral supplies the missing torque: 1.3 M (-Ki int) + 1.3 g = g.
        let expect = (heavy_model().mass_matrix(&q) * ki)
            .lu()
            .solve(&(truth.gravity(&q) * 0.3))
            .unwrap();
        assert!(
            (pid.integral() - expect).amax() < 1e-4,
            "{:?} vs {expect:?}",
            pid.integral()
        );
    }

    /// Run the set-point step against a plant limited to (60, 30) N m (gravity alone needs about
    /// (49, 22) at the set point) tick by tick for 6 s: (saturated ticks, max_t max_i |int_i| / limit_i,
    /// max |q~| over t >= 1.5 s, max |q~| over t >= 5 s).
    fn saturated_step(limit: VecN<2>) -> (u32, f64, f64, f64) {
        let (kp, kd, ki) = gains();
        let mut law = ComputedTorquePid::new(heavy_model(), kp, kd, ki, limit);
        let mut p = plant(VecN::<2>::new(60.0, 30.0));
        let traj = hold();
        let (mut sat, mut ratio, mut late, mut tail) = (0u32, 0.0f64, 0.0f64, 0.0f64);
        for n in 0..=6000u64 {
            let t = n as f64 * 1e-3;
            let input = LawInput {
                t,
                q: p.q,
                qd: p.qd,
                desired: traj.eval(t),
            };
            let out = law.compute(&input, if n == 0 { 0.0 } else { 1e-3 });
            for i in 0..2 {
                ratio = ratio.max(law.integral()[i].abs() / limit[i]);
            }
            if t >= 1.5 {
                late = late.max(input.q_err().amax());
            }
            if t >= 5.0 {
                tail = tail.max(input.q_err().amax());
            }
            if p.step(&out.tau, 1e-3).unwrap().saturated {
                sat += 1;
            }
        }
        (sat, ratio, late, tail)
    }

    #[test]
    fn clamped_integral_stays_within_limit_under_saturation_and_error_recovers() {
        // Limits above the steady-state integral (about (0.0064, -0.0014) here), far below what
        // the saturated transient would accumulate (|int| ~ 0.5 - 0.9 unclamped).
        let limit = VecN::<2>::new(0.02, 0.02);
        let (sat, ratio, late, tail) = saturated_step(limit);
        assert!(sat > 100, "the test must actually saturate ({sat} ticks)");
        assert!(
            ratio > 0.999,
            "the clamp must be active at some point (max ratio {ratio})"
        );
        assert!(ratio <= 1.0, "|int_i| / limit_i reached {ratio}");
        assert!(tail < 1e-4, "error after recovery {tail}");
        // Without the clamp the wound-up integral swings the arm far past the set point long after
        // the clamped loop has settled.
        let (sat_free, _, late_free, _) = saturated_step(VecN::repeat(f64::INFINITY));
        assert!(
            late_free > 10.0 * late,
            "max |q~| after 1.5 s: clamped {late} ({sat} saturated ticks), \
             unclamped {late_free} ({sat_free} saturated ticks)"
        );
    }
}
