//! The stand-in arm behind [`bridge_kit::Hardware`]: replace [`SimulatedLink`] with your vendor
//! SDK behind the same trait (read a sample, write a torque, hold the brakes, report limits).

use anyhow::Result;
use bridge_kit::{Hardware, Sample};

/// Stand-in hardware: a 1-DOF pendulum, I q'' + F q' + mgd sin q = tau (the `link1` arm of
/// config/pendulum_slotine_li.toml), integrated with semi-implicit Euler at the loop rate.
pub struct SimulatedLink {
    q: f64,
    qd: f64,
    tau: f64,
    braked: bool,
    dt: f64,
}

impl SimulatedLink {
    pub const INERTIA: f64 = 0.3;
    pub const FRICTION: f64 = 0.1;
    pub const MGD: f64 = 2.943;

    pub fn new(rate_hz: f64) -> Self {
        Self {
            q: 0.0,
            qd: 0.0,
            tau: 0.0,
            braked: true,
            dt: 1.0 / rate_hz,
        }
    }
}

impl Hardware<1> for SimulatedLink {
    fn read(&mut self) -> Result<Sample<1>> {
        if !self.braked {
            let qdd = (self.tau - Self::FRICTION * self.qd - Self::MGD * self.q.sin()) / Self::INERTIA;
            self.qd += qdd * self.dt;
            self.q += self.qd * self.dt;
        }
        Ok(Sample {
            q: [self.q],
            qd: [self.qd],
            tau: Some([self.tau]),
        })
    }

    fn write(&mut self, tau: &[f64; 1]) -> Result<()> {
        self.tau = tau[0];
        Ok(())
    }

    fn brakes(&mut self, on: bool) -> Result<()> {
        self.braked = on;
        if on {
            self.qd = 0.0;
        }
        Ok(())
    }

    fn torque_limit(&self) -> [f64; 1] {
        [100.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settle(link: &mut SimulatedLink, tau: f64, seconds: f64) -> Sample<1> {
        link.write(&[tau]).unwrap();
        let mut s = link.read().unwrap();
        for _ in 0..(seconds * 1000.0) as usize {
            s = link.read().unwrap();
        }
        s
    }

    #[test]
    fn braked_it_holds_and_released_it_settles_where_gravity_balances_the_torque() {
        let mut link = SimulatedLink::new(1000.0);
        let held = settle(&mut link, 2.0, 1.0);
        assert_eq!((held.q[0], held.qd[0]), (0.0, 0.0));
        link.brakes(false).unwrap();
        // Static balance of I q'' + F q' + mgd sin q = tau: sin q = tau / mgd.
        let s = settle(&mut link, 2.0, 60.0);
        let q_eq = (2.0 / SimulatedLink::MGD).asin();
        assert!((s.q[0] - q_eq).abs() < 1e-3, "q = {} vs {q_eq}", s.q[0]);
        assert!(s.qd[0].abs() < 1e-3, "qd = {}", s.qd[0]);
        assert_eq!(s.tau, Some([2.0]));
    }
}
