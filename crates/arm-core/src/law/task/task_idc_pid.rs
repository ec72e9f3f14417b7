//! Full inverse dynamics control in task space with a PID outer loop (source 003, "Full IDC + a
//! PID controller": every term of M^_x, H^ = C^_x x', G^ computed online):
//!
//!   u = M^_x(x) (x''_d - K_d x~' - K_p x~ - K_i int x~) + C^_x(x, x') x' + g^_x(x),   tau = J^T u.
//!
//! With the exact model x'' = x''_d - K_d x~' - K_p x~ - K_i int x~: per coordinate the linear
//! error dynamics x~''' + K_d x~'' + K_p x~' + K_i x~ = 0, stable iff 0 <= K_i < K_p K_d
//! (Routh; checked at construction). The integral removes the steady offset a constant model
//! error (a wrong g^_x) leaves at a set point. int x~ is integrated by explicit Euler over the
//! real dt and clamped to +-`integral_limit` per coordinate after each step (anti-windup).

use super::jt;
use crate::law::LawId;
use crate::task::{TaskInput, TaskLaw, TaskModel, TaskOutput, TaskVec, MAX_TASK};

#[derive(Debug, Clone, PartialEq)]
pub struct TaskIdcPid {
    pub kp: TaskVec,
    pub kd: TaskVec,
    pub ki: TaskVec,
    /// Bound on |int x~_i| (>= 0; infinite = no clamp).
    pub integral_limit: TaskVec,
    integral: TaskVec,
}

impl TaskIdcPid {
    /// Fails unless kp, kd > 0, 0 <= ki < kp kd and integral_limit >= 0 on each of the model's
    /// task coordinates (padded ones see x~ = 0 and are not checked).
    pub fn new(
        model: &dyn TaskModel,
        kp: TaskVec,
        kd: TaskVec,
        ki: TaskVec,
        integral_limit: TaskVec,
    ) -> Result<Self, String> {
        for i in 0..model.task_dim().min(MAX_TASK) {
            if !(kp[i] > 0.0 && kd[i] > 0.0) {
                return Err(format!("coordinate {i}: kp = {} and kd = {} must be > 0", kp[i], kd[i]));
            }
            if !(ki[i] >= 0.0 && ki[i] < kp[i] * kd[i]) {
                return Err(format!(
                    "coordinate {i}: ki = {} must satisfy 0 <= ki < kp kd = {} (Routh)",
                    ki[i],
                    kp[i] * kd[i]
                ));
            }
            if integral_limit[i].is_nan() || integral_limit[i] < 0.0 {
                return Err(format!(
                    "coordinate {i}: integral_limit = {} must be >= 0",
                    integral_limit[i]
                ));
            }
        }
        Ok(Self {
            kp,
            kd,
            ki,
            integral_limit,
            integral: TaskVec::zeros(),
        })
    }

    /// The current int x~ (after clamping).
    pub fn integral(&self) -> &TaskVec {
        &self.integral
    }
}

impl TaskLaw for TaskIdcPid {
    fn id(&self) -> LawId {
        LawId::TaskIdcPid
    }
    fn compute(&mut self, model: &dyn TaskModel, x: &TaskInput, dt: f64) -> TaskOutput {
        let (e, ed) = (x.x_err(), x.xd_err());
        if dt > 0.0 {
            self.integral += e * dt;
            for i in 0..MAX_TASK {
                let l = self.integral_limit[i];
                self.integral[i] = self.integral[i].clamp(-l, l);
            }
        }
        let a = x.desired.qdd
            - self.kd.component_mul(&ed)
            - self.kp.component_mul(&e)
            - self.ki.component_mul(&self.integral);
        let st = x.st;
        let u = st.m * a + st.c * st.xd + st.g;
        TaskOutput {
            tau: jt(model, st, &u),
            r: ed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::task_gains;
    use super::super::test_model::*;
    use super::*;
    use crate::model::{ArmModel, VecN};

    fn law(ki: f64, limit: f64) -> TaskIdcPid {
        TaskIdcPid::new(
            &LewisTask::new(lewis(true)),
            task_gains(&[100.0, 100.0]),
            task_gains(&[20.0, 20.0]),
            task_gains(&[ki, ki]),
            task_gains(&[limit, limit]),
        )
        .unwrap()
    }

    #[test]
    fn exact_model_error_follows_the_linear_error_dynamics() {
        // x~''' + K_d x~'' + K_p x~' + K_i x~ = 0 from x~(0), x~'(0) = -x'_d(0) (start at rest),
        // int x~(0) = 0, integrated alongside with RK4 at 0.1 ms.
        let (kp, kd, ki) = (100.0, 20.0, 200.0);
        let mut lin: Option<[VecN<3>; 2]> = None;
        let (mut worst, mut e0, mut tail) = (0.0f64, 0.0f64, 0.0f64);
        let f = |z: &VecN<3>| VecN::<3>::new(z[1], z[2], -ki * z[0] - kp * z[1] - kd * z[2]);
        run(
            Box::new(law(ki, f64::INFINITY)),
            LewisTask::new(lewis(true)),
            lewis(true),
            off_circle_start(),
            &test_circle(),
            4.0,
            |k| {
                // State z = (int x~, x~, x~') per coordinate.
                let lz = lin.get_or_insert_with(|| {
                    e0 = k.x_err.amax();
                    let xd_d = test_circle().eval(0.0).qd;
                    let xd = VecN::<2>::new(k.st.xd[0] - xd_d[0], k.st.xd[1] - xd_d[1]);
                    [0, 1].map(|i| VecN::<3>::new(0.0, k.x_err[i], xd[i]))
                });
                for (i, zi) in lz.iter_mut().enumerate() {
                    worst = worst.max((zi[1] - k.x_err[i]).abs());
                    for _ in 0..10 {
                        let h = 1e-4;
                        let z = *zi;
                        let k1 = f(&z);
                        let k2 = f(&(z + k1 * (h / 2.0)));
                        let k3 = f(&(z + k2 * (h / 2.0)));
                        let k4 = f(&(z + k3 * h));
                        *zi = z + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
                    }
                }
                if k.t > 3.0 {
                    tail = tail.max(k.x_err.amax());
                }
            },
        );
        eprintln!("task_idc_pid: |x~(0)| {e0:.3e} m, max |x~ - linear prediction| {worst:.3e} m, tail {tail:.3e} m");
        assert!(e0 > 0.05, "start off the circle: {e0}");
        assert!(
            worst < 0.02 * e0,
            "deviation from the linear error dynamics {worst} (x~(0) {e0})"
        );
        assert!(tail < 1e-4, "tail |x~| {tail}");
    }

    #[test]
    fn the_integral_removes_the_offset_of_a_wrong_model_unless_clamped_below_it() {
        let mut heavy = lewis(true);
        heavy.set_theta(&(heavy.theta() * 1.3));
        let (target, q0) = ([1.1, 0.9], ik([1.3, 0.5]));
        let tail = |ki: f64, limit: f64| {
            let mut worst = 0.0f64;
            run(
                Box::new(law(ki, limit)),
                LewisTask::new(heavy.clone()),
                lewis(true),
                q0,
                &hold(target),
                10.0,
                |k| {
                    if k.t > 8.0 {
                        worst = worst.max(k.x_err.amax());
                    }
                },
            );
            worst
        };
        let pd = tail(0.0, f64::INFINITY);
        let pid = tail(200.0, f64::INFINITY);
        eprintln!("task_idc_pid: set point, 30 % heavy model: tail |x~| PD {pd:.3e}, PID {pid:.3e} m");
        assert!(pd > 1e-3 && pid < 1e-3 * pd, "PD {pd} vs PID {pid}");
        // A clamp below the integral the offset needs leaves part of the offset.
        let clamped = tail(200.0, 1e-4);
        assert!(clamped > 0.3 * pd, "clamped {clamped} vs PD {pd}");
    }

    #[test]
    fn the_integral_is_clamped_and_unstable_gains_are_refused() {
        let mut l = law(200.0, 0.01);
        let model = LewisTask::new(lewis(true));
        let st = crate::task::TaskState::default();
        let d = crate::trajectory::Desired {
            q: crate::task::task_vec(&[1.0, 0.0]),
            qd: TaskVec::zeros(),
            qdd: TaskVec::zeros(),
        };
        let q = crate::model::dynamic::Joints::zeros();
        for _ in 0..100 {
            let x = TaskInput {
                t: 0.0,
                q: &q,
                qd: &q,
                st: &st,
                desired: &d,
            };
            l.compute(&model, &x, 1e-3);
            assert!(l.integral().amax() <= 0.01, "{:?}", l.integral());
        }
        assert_eq!(l.integral()[0], -0.01);
        assert!(TaskIdcPid::new(
            &model,
            task_gains(&[100.0]),
            task_gains(&[20.0]),
            task_gains(&[2000.0]),
            task_gains(&[1.0])
        )
        .is_err());
        assert!(TaskIdcPid::new(
            &model,
            task_gains(&[100.0]),
            task_gains(&[20.0]),
            task_gains(&[-1.0]),
            task_gains(&[1.0])
        )
        .is_err());
    }
}
