//! A minimal bridge to start a new arm from. It speaks the plant side of the wire contract
//! (docs/WIRE.md) through `bridge-kit` and drives any [`bridge_kit::Hardware`] (the one trait a
//! hardware bridge implements): replace [`SimulatedLink`] with your SDK, set [`ARM`] to your
//! arm, and run `armctl conformance` against it (docs/BRIDGE.md).
//!
//! Per period, on absolute CLOCK_MONOTONIC deadlines: read the arm, take the newest valid
//! command, let the watchdog decide the torque (brakes before the first command and after a
//! FINAL one; the safe action after `command_timeout`), clip it at the arm's announced torque
//! limits, write it, and publish the state.

pub mod sim;

use anyhow::Result;
pub use bridge_kit::{announcement, ArmSpec, Hardware, Sample};
use bridge_kit::{PlantSide, Transition};
use clap::Parser;
use msgs::{pack, state_flags, JointState, MAX_DOF};
use scenario::WatchdogAction;
pub use sim::SimulatedLink;
use std::process::ExitCode;
use transport::clock::{now_ns, Schedule, WaitStrategy};
use transport::process::StopFlag;

/// The arm of this skeleton, the simulated 1-DOF link: edit for your arm.
pub const ARM: ArmSpec = ArmSpec {
    model: "link1",
    rate_hz: 1000.0,
    command_timeout_ns: 5_000_000,
    max_command_age_ns: 100_000_000,
    watchdog: WatchdogAction::Damping,
    damping: &[2.0],
};

#[derive(Debug, Parser)]
#[command(
    version,
    name = "bridge-skeleton",
    about = "Minimal armctl bridge (simulated 1-DOF link)"
)]
pub struct Args {
    /// Instance name: services live under armctl/<instance>/.
    #[arg(long, default_value = "default", value_parser = transport::process::instance_name)]
    pub instance: String,
    /// Stop after this many seconds (default: until SIGINT/SIGTERM).
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub duration: Option<f64>,
}

pub fn main() -> ExitCode {
    main_with(std::env::args_os())
}

pub fn main_with(argv: impl IntoIterator<Item = std::ffi::OsString>) -> ExitCode {
    let args = Args::parse_from(argv);
    transport::process::init_logging("bridge-skeleton");
    let stop = match transport::process::stop_flag_or_exit("bridge-skeleton") {
        Ok(s) => s,
        Err(code) => return code,
    };
    let result = run(&args, &ARM, SimulatedLink::new(ARM.rate_hz), &stop);
    transport::process::finish(
        "bridge-skeleton",
        result.map(|n| format!("bridge done: {n} states published")),
    )
}

/// The bridge, until `stop` or the duration; the arm is left safe however it ends.
pub fn run<const N: usize, H: Hardware<N>>(args: &Args, arm: &ArmSpec, mut hw: H, stop: &StopFlag) -> Result<u64> {
    let mut side = PlantSide::for_hardware(&args.instance, arm, &hw)?;
    hw.brakes(true)?;
    // Whatever ends the loop (stop, duration, an error of the SDK or of iceoryx2), the arm is
    // left safe: no torque, brakes on.
    let result = run_loop(args, arm, &mut hw, &mut side, stop);
    let safe = hw.write(&[0.0; N]).and_then(|_| hw.brakes(true));
    side.finish();
    tracing::info!("{}", side.stats.line());
    let states = result?;
    safe?;
    Ok(states)
}

fn run_loop<const N: usize, H: Hardware<N>>(
    args: &Args,
    arm: &ArmSpec,
    hw: &mut H,
    side: &mut PlantSide,
    stop: &StopFlag,
) -> Result<u64> {
    let period = (1e9 / arm.rate_hz) as u64;
    side.announce()?;
    tracing::info!(instance = %args.instance, "bridge up: {} with {N} joints at {} Hz; brakes on until the first command", arm.model, arm.rate_hz);
    let start = now_ns();
    let end = args.duration.map(|d| start + (d * 1e9) as u64);
    let mut sched = Schedule::starting_at(start + period, period);
    while !stop.is_set() {
        let wake = sched.wait_with(WaitStrategy::Block);
        if end.is_some_and(|e| wake.now_ns >= e) {
            break;
        }
        side.stats.lateness.record(wake.now_ns.saturating_sub(wake.deadline_ns));
        let sample = hw.read()?;
        // The contract's clock: CLOCK_MONOTONIC when q was sampled. An SDK with its own clock
        // is converted here, never in the controller.
        let stamp = now_ns();
        if let Some(c) = side.poll_commands()?.last() {
            side.take(c, stamp);
        }
        match side.update_watchdog(stamp) {
            Some(Transition::BrakesReleased) => hw.brakes(false)?,
            // The controller ended its run on purpose (FINAL): brakes on until the next one.
            Some(Transition::Ended) => hw.brakes(true)?,
            Some(Transition::Engaged) | Some(Transition::Released) | None => {}
        }
        let mut tau = [0.0; N];
        let mut saturated = false;
        if !side.watchdog.braked() {
            // Never beyond the announced tau_max, whatever the controller or the watchdog asks.
            let (out, clipped) = side.saturate(&side.watchdog.output(&sample.qd));
            tau.copy_from_slice(&out[..N]);
            saturated = clipped;
        }
        hw.write(&tau)?;
        let mut flags = side.watchdog.state_flags();
        if saturated {
            flags |= state_flags::TORQUE_SATURATED;
        }
        let measured = sample.tau.map(|t| {
            flags |= state_flags::HAS_MEASURED_TORQUE;
            pack::<MAX_DOF>(&t)
        });
        side.publish(JointState {
            seq: 0, // set by publish
            stamp_ns: stamp,
            dof: N as u32,
            flags,
            q: pack(&sample.q),
            qd: pack(&sample.qd),
            tau_measured: measured.unwrap_or([0.0; MAX_DOF]),
        })?;
    }
    Ok(side.stats.states)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::rc::Rc;

    /// What the arm was last told.
    #[derive(Default)]
    struct Seen {
        tau: Option<f64>,
        braked: Option<bool>,
    }

    /// The simulated link whose SDK read fails at the `fail_at`-th call.
    struct FlakyArm {
        inner: SimulatedLink,
        reads: u32,
        fail_at: u32,
        seen: Rc<RefCell<Seen>>,
    }

    impl Hardware<1> for FlakyArm {
        fn read(&mut self) -> Result<Sample<1>> {
            self.reads += 1;
            if self.reads == self.fail_at {
                anyhow::bail!("SDK read failed");
            }
            self.inner.read()
        }
        fn write(&mut self, tau: &[f64; 1]) -> Result<()> {
            self.seen.borrow_mut().tau = Some(tau[0]);
            self.inner.write(&[7.0])
        }
        fn brakes(&mut self, on: bool) -> Result<()> {
            self.seen.borrow_mut().braked = Some(on);
            self.inner.brakes(on)
        }
        fn torque_limit(&self) -> [f64; 1] {
            self.inner.torque_limit()
        }
    }

    #[test]
    fn the_announcement_carries_the_hardware_limits() {
        let info = announcement(&ARM, &SimulatedLink::new(ARM.rate_hz)).unwrap();
        assert_eq!(info.validate(), Ok(()));
        assert_eq!((info.model_name(), info.dof), ("link1", 1));
        assert_eq!(info.tau_max[..2], [100.0, 0.0]);
        assert_eq!(info.qd_max[0], f64::INFINITY);
        assert_eq!((info.q_min[0], info.q_max[0]), (f64::NEG_INFINITY, f64::INFINITY));
    }

    #[test]
    fn an_sdk_error_leaves_the_arm_without_torque_and_braked() {
        let seen = Rc::new(RefCell::new(Seen::default()));
        let arm = FlakyArm {
            inner: SimulatedLink::new(ARM.rate_hz),
            reads: 0,
            fail_at: 30,
            seen: seen.clone(),
        };
        let args = Args {
            instance: format!("test-skeleton-{}", std::process::id()),
            duration: Some(5.0),
        };
        let err = run(&args, &ARM, arm, &StopFlag::manual()).unwrap_err();
        assert!(err.to_string().contains("SDK read failed"), "{err:#}");
        let s = seen.borrow();
        assert_eq!((s.tau, s.braked), (Some(0.0), Some(true)));
    }
}
