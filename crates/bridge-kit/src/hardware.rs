//! The arm, as a bridge sees it: [`Hardware`] is the one trait a hardware bridge implements
//! (read, write, brakes, limits), and [`ArmSpec`] is what the bridge announces and how it
//! protects the arm. bridge-skeleton drives a simulated link through them; a real bridge puts
//! its vendor SDK behind the same trait and keeps the skeleton's loop.

use crate::{CommandCheck, PlantPorts, PlantSide, Watchdog};
use anyhow::{bail, Result};
use msgs::{PlantInfo, MAX_DOF};
use scenario::WatchdogAction;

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

/// What a bridge announces besides the [`Hardware`] limits, and how it protects the arm. (Not
/// to be confused with `scenario::ArmSpec`, the controller's model of the arm.)
#[derive(Debug, Clone)]
pub struct ArmSpec {
    /// The `arm.model` of the controller's scenario (the handshake compares it).
    pub model: &'static str,
    pub rate_hz: f64,
    /// No valid command for this long: the watchdog action.
    pub command_timeout_ns: u64,
    /// Commands answering older states are rejected (at most 1 s by the contract).
    pub max_command_age_ns: u64,
    pub watchdog: WatchdogAction,
    /// Per joint, for `WatchdogAction::Damping`: tau = -d q', N m s/rad.
    pub damping: &'static [f64],
}

/// The PlantInfo a bridge for `hw` announces: `arm`'s model, rate and watchdog time with the
/// limits `hw` reports (padding past N stays 0). An error, before any port opens, if the
/// controller would refuse it (`PlantInfo::validate`) or the damping does not give one value
/// per joint: a bridge never starts with a limit or a safe action it did not mean.
pub fn announcement<const N: usize, H: Hardware<N>>(arm: &ArmSpec, hw: &H) -> Result<PlantInfo> {
    if N == 0 || N > MAX_DOF {
        bail!("the bridge's arm has {N} joints; the contract carries 1..={MAX_DOF}");
    }
    if arm.watchdog == WatchdogAction::Damping && arm.damping.len() != N {
        bail!(
            "ArmSpec.damping has {} values for {N} joints (the Damping watchdog needs one per joint)",
            arm.damping.len()
        );
    }
    let mut info = PlantInfo::unlimited(arm.model, N, arm.rate_hz, arm.command_timeout_ns, false);
    let (q_min, q_max) = hw.position_limits();
    info.tau_max[..N].copy_from_slice(&hw.torque_limit());
    info.qd_max[..N].copy_from_slice(&hw.velocity_limit());
    info.q_min[..N].copy_from_slice(&q_min);
    info.q_max[..N].copy_from_slice(&q_max);
    if let Err(e) = info.validate() {
        bail!("the bridge's own announcement is invalid: {e} (check ArmSpec and the Hardware limits)");
    }
    Ok(info)
}

impl PlantSide {
    /// The plant side of a real-time bridge for `hw`: ports on `<instance>/plant`, the
    /// [`announcement`], and the command checks and watchdog of `arm`.
    pub fn for_hardware<const N: usize, H: Hardware<N>>(instance: &str, arm: &ArmSpec, hw: &H) -> Result<Self> {
        let info = announcement(arm, hw)?;
        Ok(Self::new(
            PlantPorts::open(instance, "plant")?,
            info,
            CommandCheck::new(N, arm.max_command_age_ns),
            Watchdog::new(N, arm.command_timeout_ns, arm.watchdog, arm.damping),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::LimitField;

    /// A 3-joint arm with every kind of limit; only the limits are used here.
    struct Limited {
        tau: [f64; 3],
    }

    impl Hardware<3> for Limited {
        fn read(&mut self) -> Result<Sample<3>> {
            bail!("not read in these tests")
        }
        fn write(&mut self, _: &[f64; 3]) -> Result<()> {
            Ok(())
        }
        fn brakes(&mut self, _: bool) -> Result<()> {
            Ok(())
        }
        fn torque_limit(&self) -> [f64; 3] {
            self.tau
        }
        fn velocity_limit(&self) -> [f64; 3] {
            [2.0, 2.5, f64::INFINITY]
        }
        fn position_limits(&self) -> ([f64; 3], [f64; 3]) {
            ([-2.9, -1.8, f64::NEG_INFINITY], [2.9, 1.7, f64::INFINITY])
        }
    }

    const SPEC: ArmSpec = ArmSpec {
        model: "three",
        rate_hz: 500.0,
        command_timeout_ns: 10_000_000,
        max_command_age_ns: 100_000_000,
        watchdog: WatchdogAction::Damping,
        damping: &[1.0, 2.0, 3.0],
    };

    #[test]
    fn the_announcement_carries_every_hardware_limit_and_zero_padding() {
        let info = announcement(
            &SPEC,
            &Limited {
                tau: [87.0, 87.0, 12.0],
            },
        )
        .unwrap();
        assert_eq!((info.model_name(), info.dof, info.rate_hz), ("three", 3, 500.0));
        assert_eq!(info.command_timeout_ns, 10_000_000);
        assert_eq!(info.tau_max[..4], [87.0, 87.0, 12.0, 0.0]);
        assert_eq!(info.qd_max[..4], [2.0, 2.5, f64::INFINITY, 0.0]);
        assert_eq!(info.q_min[..4], [-2.9, -1.8, f64::NEG_INFINITY, 0.0]);
        assert_eq!(info.q_max[..4], [2.9, 1.7, f64::INFINITY, 0.0]);
        assert!(info.tau_max[3..].iter().chain(&info.q_max[3..]).all(|&x| x == 0.0));
    }

    #[test]
    fn a_limit_the_controller_would_refuse_stops_the_bridge_before_it_starts() {
        for bad in [0.0, -5.0, f64::NAN] {
            let err = announcement(&SPEC, &Limited { tau: [87.0, bad, 12.0] }).unwrap_err();
            let want = msgs::InfoDefect::Limit {
                field: LimitField::TauMax,
                joint: 1,
                value: bad,
            };
            assert!(err.to_string().contains(&want.to_string()), "{bad}: {err}");
        }
    }

    #[test]
    fn damping_needs_one_value_per_joint() {
        let short = ArmSpec {
            damping: &[1.0, 2.0],
            ..SPEC
        };
        let err = announcement(&short, &Limited { tau: [1.0; 3] }).unwrap_err();
        assert!(err.to_string().contains("2 values for 3 joints"), "{err}");
        // Another action does not use the damping.
        let zero = ArmSpec {
            watchdog: WatchdogAction::Zero,
            ..short
        };
        announcement(&zero, &Limited { tau: [1.0; 3] }).unwrap();
    }
}
