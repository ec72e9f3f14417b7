//! PD + gravity compensation (Takegaki-Arimoto): tau = g^(q) - K_p q~ - K_d q'.
//! Globally asymptotically stable for a constant q_d; for a moving q_d the error stays bounded
//! only, and a gravity-model error leaves an offset of about -K_p^-1 (g - g^).

use super::{ControlLaw, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN};

#[derive(Debug, Clone)]
pub struct PdGravity<const N: usize, const P: usize, M: ArmModel<N, P>> {
    /// The controller's model (g^ is evaluated at its theta).
    pub model: M,
    pub kp: MatN<N>,
    pub kd: MatN<N>,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for PdGravity<N, P, M> {
    fn id(&self) -> LawId {
        LawId::PdGravity
    }
    fn compute(&mut self, x: &LawInput<N>, _dt: f64) -> LawOutput<N> {
        let tau = self.model.gravity(&x.q) - self.kp * x.q_err() - self.kd * x.qd;
        LawOutput { tau, s: x.qd_err() }
    }
}
