//! The arm, as the bridge sees it. Replace [`SimulatedLink`] with your vendor SDK behind the
//! same trait: read a sample, write a torque, hold the brakes.

use anyhow::Result;

/// One sample of the arm, in the model's joint order and units (rad, rad/s, N m).
#[derive(Debug, Clone, Copy)]
pub struct Sample<const N: usize> {
    pub q: [f64; N],
    pub qd: [f64; N],
    /// Measured joint torque, if the arm has torque sensors.
    pub tau: Option<[f64; N]>,
}

/// What a bridge needs from the arm. Every call happens once per period on the loop thread:
/// keep them short and allocation-free (a vendor SDK that blocks belongs in its own thread,
/// handing samples over through a lock-free queue).
pub trait Hardware<const N: usize> {
    /// The newest sample (called at the start of each period).
    fn read(&mut self) -> Result<Sample<N>>;
    /// Apply `tau` until the next call (called once per period, after `read`).
    fn write(&mut self, tau: &[f64; N]) -> Result<()>;
    /// Engage (`true`) or release the brakes. Engaged until the first valid command.
    fn brakes(&mut self, on: bool) -> Result<()>;
    /// The arm's own torque limits, N m (> 0; `f64::INFINITY` = none): the bridge announces them
    /// (`PlantInfo::tau_max`) and clips every torque at them (flagging `TORQUE_SATURATED`).
    fn torque_limit(&self) -> [f64; N];
    /// The arm's joint velocity limits, rad/s (> 0), announced as `PlantInfo::qd_max` so the
    /// controller can stay within them. Default: none.
    fn velocity_limit(&self) -> [f64; N] {
        [f64::INFINITY; N]
    }
    /// The arm's joint position limits (min, max), rad, announced as `PlantInfo::q_min` /
    /// `q_max`. Default: none.
    fn position_limits(&self) -> ([f64; N], [f64; N]) {
        ([f64::NEG_INFINITY; N], [f64::INFINITY; N])
    }
}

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
