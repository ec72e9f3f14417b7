//! Slotine-Li adaptive control:
//!   tau = Y(q, q', q'_r, q''_r) theta^ - K_D s,   theta^' = -Gamma Y^T s,
//! with q'_r = q'_d - Lambda q~, q''_r = q''_d - Lambda q~', s = q~' + Lambda q~.
//! V = 1/2 s^T M s + 1/2 theta~^T Gamma^-1 theta~ gives V' = -s^T K_D s: q~ -> 0 from any
//! theta^(0); theta^ -> theta only under persistent excitation. Needs neither q'' nor M^-1.
//! The update may carry the drift protections of [`Adaptation`] (off by default).

use super::{Adaptation, ControlLaw, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN, VecN};
use nalgebra::SVector;

#[derive(Debug, Clone)]
pub struct SlotineLi<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// Supplies the regressor only (Y does not depend on theta).
    pub model: M,
    pub kd: MatN<N>,
    pub lambda: MatN<N>,
    /// Gamma and the drift protections.
    pub adapt: Adaptation<P>,
    theta_hat: SVector<f64, P>,
    /// The model's parameters in use (p <= P): Y's columns past p are zero.
    p: usize,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> SlotineLi<N, P, M> {
    /// The plain law with adaptation gain `gamma`.
    pub fn new(model: M, kd: MatN<N>, lambda: MatN<N>, gamma: SVector<f64, P>, theta0: SVector<f64, P>) -> Self {
        Self::with_adaptation(model, kd, lambda, Adaptation::plain(gamma), theta0)
    }

    pub fn with_adaptation(
        model: M,
        kd: MatN<N>,
        lambda: MatN<N>,
        adapt: Adaptation<P>,
        theta0: SVector<f64, P>,
    ) -> Self {
        let p = model.n_params();
        Self {
            model,
            kd,
            lambda,
            adapt,
            theta_hat: theta0,
            p,
        }
    }

    pub fn theta_hat(&self) -> &SVector<f64, P> {
        &self.theta_hat
    }
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for SlotineLi<N, P, M> {
    fn id(&self) -> LawId {
        LawId::SlotineLi
    }
    fn compute(&mut self, x: &LawInput<N>, dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let qr_d = x.desired.qd - self.lambda * e;
        let qr_dd = x.desired.qdd - self.lambda * ed;
        let s = ed + self.lambda * e;
        let y = self.model.regressor(&x.q, &x.qd, &qr_d, &qr_dd);
        // Y is zero outside its top-left n x p block and s past n, so both products run over
        // the p columns in use only; over all N rows (fixed length, no bounds checks), whose
        // padded terms add exact zeros. Summed in nalgebra's order: bit-identical to
        // Y^T s and Y theta^ over the whole matrix.
        let p = self.p;
        let cols = y.as_slice(); // column-major: column k is cols[k N..(k + 1) N]
        let mut yts = SVector::<f64, P>::zeros();
        for (k, col) in cols.chunks_exact(N).take(p).enumerate() {
            yts[k] = col.iter().zip(s.iter()).fold(0.0, |acc, (y, s)| acc + y * s);
        }
        // Explicit Euler over the real elapsed time, using this sample's information first.
        self.adapt.step_active(&mut self.theta_hat, &yts, s.norm(), dt, p);
        let mut y_theta = VecN::<N>::zeros();
        for (col, t) in cols.chunks_exact(N).take(p).zip(self.theta_hat.iter()) {
            for (acc, y) in y_theta.iter_mut().zip(col) {
                *acc += y * t;
            }
        }
        let tau = y_theta - self.kd * s;
        LawOutput { tau, s }
    }
    fn estimates(&self) -> &[f64] {
        &self.theta_hat.as_slice()[..self.model.n_params()]
    }
    fn estimate_names(&self) -> &[&'static str] {
        self.model.param_names()
    }
    fn saturated(&mut self, asked: &VecN<N>, applied: &VecN<N>, plant_saturated: bool) {
        self.adapt.command_sent(
            &mut self.theta_hat,
            asked.as_slice(),
            applied.as_slice(),
            plant_saturated,
        );
    }
}
