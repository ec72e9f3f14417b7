//! Computed torque (PD): tau = M^(q) [q''_d - K_d q~' - K_p q~] + C^(q,q') q' + F^ q' + g^(q).
//! With an exact model the error obeys q~'' + K_d q~' + K_p q~ = 0; the model here is the
//! controller's own (possibly deliberately wrong) parameter vector.

use super::{ControlLaw, LawId, LawInput, LawOutput};
use crate::model::{ArmModel, MatN};

#[derive(Debug, Clone)]
pub struct ComputedTorque<const N: usize, const P: usize, M: ArmModel<N, P>> {
    pub model: M,
    pub kp: MatN<N>,
    pub kd: MatN<N>,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> ControlLaw<N> for ComputedTorque<N, P, M> {
    fn id(&self) -> LawId {
        LawId::ComputedTorque
    }
    fn compute(&mut self, x: &LawInput<N>, _dt: f64) -> LawOutput<N> {
        let (e, ed) = (x.q_err(), x.qd_err());
        let v = x.desired.qdd - self.kd * ed - self.kp * e;
        // M^ v + C^ q' + F^ q' + g^ is the model's inverse dynamics with xi = q', zeta = v.
        let tau = self.model.inverse_dynamics(&x.q, &x.qd, &x.qd, &v);
        LawOutput { tau, s: ed }
    }
}
