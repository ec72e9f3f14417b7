//! udp-sim-device: the simulated arm (the plant's true model, RK4, as in plant-sim-node)
//! behind the UDP protocol, behaving as a real arm's controller box does: at rate_hz on absolute
//! deadlines it sends a state datagram and applies the newest command datagram (zero-order hold,
//! from the instant it arrived), holds its brakes until the first command, and applies zero
//! torque on its own if no command datagram arrives for the plant's command timeout. It reads the
//! plant's description only (`--plant FILE`, or the plant's part of a scenario with `--config`).
//!
//! A receiver thread blocks on the socket and stamps each datagram at arrival, handing it to the
//! loop through a wait-free ring; so the round trip it measures (state sent -> command answering
//! it received) is not rounded up to the loop's period.

use crate::proto::{self, command_flags, DeviceState, MalformedCounts, COMMAND_LEN, STATE_LEN};
use anyhow::{anyhow, Context, Result};
use arm_core::model::{pad, Arm, ArmModel, VecN, MAX_DOF, MAX_PARAMS};
use arm_core::sim::Plant;
use arm_core::stats::{Histogram, Percentiles};
use bridge_kit::Watchdog;
use clap::Parser;
use msgs::pack;
use scenario::{PlantDescription, WatchdogAction};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use transport::clock::{now_ns, Schedule};
use transport::process::{init_logging, StopFlag, EXIT_CONFIG};

#[derive(Debug, Parser)]
#[command(
    version,
    name = "udp-sim-device",
    about = "Simulated arm speaking the armctl UDP protocol"
)]
#[command(group = clap::ArgGroup::new("input").required(true).args(["config", "plant"]))]
pub struct Args {
    /// Scenario file (TOML): its plant's part (the true arm, its rate and command timeout).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Plant description file (TOML: [arm], [plant], [conditions], [run] rate_hz).
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Local address to receive commands on, HOST:PORT.
    #[arg(long)]
    pub listen: String,
    /// The bridge's address, HOST:PORT (states go there; datagrams from elsewhere are ignored).
    #[arg(long)]
    pub bridge: String,
    /// Run length in seconds (wall); without it, until SIGINT/SIGTERM.
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub duration: Option<f64>,
    /// Write the device's report (round trip, counts) as JSON to this file at the end.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// How to wait for the next deadline: block (sleep), spin or hybrid. Spinning is opt-in.
    #[arg(long, default_value = "block")]
    pub wait: transport::ipc::WaitStrategy,
}

pub fn main_with(argv: impl IntoIterator<Item = std::ffi::OsString>) -> ExitCode {
    let args = Args::parse_from(argv);
    init_logging("udp-sim-device");
    let loaded = scenario::load_plant_given(args.plant.as_deref(), args.config.as_deref());
    let plant = match loaded {
        Ok(p) => p,
        Err(e) => {
            eprintln!("udp-sim-device: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    let addrs = crate::bridge::resolve("--listen", &args.listen)
        .and_then(|l| Ok((l, crate::bridge::resolve("--bridge", &args.bridge)?)));
    let (listen, bridge) = match addrs {
        Ok(a) => a,
        Err(e) => {
            eprintln!("udp-sim-device: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    let stop = match transport::process::stop_flag_or_exit("udp-sim-device") {
        Ok(s) => s,
        Err(code) => return code,
    };
    let result = Runner {
        s: &plant,
        args: &args,
        listen,
        bridge,
        stop: &stop,
    }
    .run();
    let result = result.and_then(|r| {
        if let Some(path) = &args.report {
            let text = serde_json::to_string_pretty(&r.json()).expect("serialisable");
            std::fs::write(path, text + "\n").with_context(|| format!("cannot write --report {}", path.display()))?;
        }
        Ok(r)
    });
    transport::process::finish("udp-sim-device", result)
}

/// What one device run did; printed at the end and written with `--report`.
#[derive(Debug, Default)]
pub struct DeviceReport {
    pub states_sent: u64,
    pub send_errors: u64,
    pub commands_received: u64,
    /// Commands flagged SAFE (the bridge's watchdog torque).
    pub safe_commands: u64,
    /// Largest |tau| of any SAFE command.
    pub safe_max_abs_tau: f64,
    /// Runs of SAFE commands (the bridge's watchdog engaging).
    pub safe_episodes: u64,
    /// SAFE commands while braked: the brakes stay on.
    pub safe_while_braked: u64,
    pub malformed: MalformedCounts,
    /// Datagrams lost because the loop did not take them in time (ring full).
    pub rx_overflow: u64,
    /// Times the device's own command timeout fired.
    pub device_timeouts: u64,
    pub timeout_periods: u64,
    /// State datagram sent -> the first controller command answering it received.
    pub round_trip: Percentiles,
    pub lateness: Percentiles,
}

fn us(p: &Percentiles) -> serde_json::Value {
    let f = |v: u64| v as f64 / 1e3;
    serde_json::json!({
        "count": p.count, "p50": f(p.p50), "p90": f(p.p90), "p99": f(p.p99), "p999": f(p.p999),
        "max": f(p.max), "mean": p.mean / 1e3,
    })
}

impl DeviceReport {
    pub fn json(&self) -> serde_json::Value {
        let malformed: serde_json::Map<String, serde_json::Value> = self
            .malformed
            .by_kind()
            .map(|(k, n)| (k.to_string(), n.into()))
            .collect();
        serde_json::json!({
            "states_sent": self.states_sent,
            "send_errors": self.send_errors,
            "commands_received": self.commands_received,
            "safe_commands": self.safe_commands,
            "safe_max_abs_tau": self.safe_max_abs_tau,
            "safe_episodes": self.safe_episodes,
            "safe_while_braked": self.safe_while_braked,
            "malformed": malformed,
            "malformed_total": self.malformed.total(),
            "rx_overflow": self.rx_overflow,
            "device_timeouts": self.device_timeouts,
            "timeout_periods": self.timeout_periods,
            "round_trip_us": us(&self.round_trip),
            "lateness_us": us(&self.lateness),
        })
    }
}

impl std::fmt::Display for DeviceReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let rt = &self.round_trip;
        write!(
            f,
            "device done: {} states sent, {} commands received ({} safe in {} episodes, max |tau| {}), {} malformed, own timeout {} times; round trip (state sent -> answering command received) p50 {:.1} us, p99 {:.1} us, max {:.1} us over {} commands",
            self.states_sent,
            self.commands_received,
            self.safe_commands,
            self.safe_episodes,
            self.safe_max_abs_tau,
            self.malformed.total(),
            self.device_timeouts,
            rt.p50 as f64 / 1e3,
            rt.p99 as f64 / 1e3,
            rt.max as f64 / 1e3,
            rt.count
        )
    }
}

struct Runner<'a> {
    s: &'a PlantDescription,
    args: &'a Args,
    listen: SocketAddr,
    bridge: SocketAddr,
    stop: &'a StopFlag,
}

/// A datagram as the receiver thread saw it.
#[derive(Clone, Copy)]
struct Rx {
    at_ns: u64,
    len: usize,
    buf: [u8; COMMAND_LEN + 1],
}

/// States remembered for the round trip: a command answering an older one is not timed.
const SENT_RING: usize = 1024;

impl Runner<'_> {
    /// Every arm runs as one model type, padded to MAX_DOF joints (`arm_core::model::dynamic`).
    fn run(self) -> Result<DeviceReport> {
        let s = self.s;
        let truth = s.plant_model();
        let dof = truth.dof();
        let plant = s.build_plant::<MAX_DOF, MAX_PARAMS, Arm>(truth);
        let sock = UdpSocket::bind(self.listen).with_context(|| format!("cannot bind --listen {}", self.listen))?;
        sock.connect(self.bridge)
            .with_context(|| format!("cannot set the bridge address --bridge {}", self.bridge))?;
        let rx_sock = sock.try_clone()?;
        // Short enough to notice the end of the run promptly; datagrams wake it at once.
        rx_sock.set_read_timeout(Some(Duration::from_millis(50)))?;
        let (mut tx, mut rx) = rtrb::RingBuffer::<Rx>::new(64);
        let done = Arc::new(AtomicBool::new(false));
        let overflow = Arc::new(AtomicU64::new(0));
        let receiver = {
            let (done, overflow) = (done.clone(), overflow.clone());
            std::thread::Builder::new()
                .name("udp-rx".into())
                .spawn(move || -> std::io::Result<()> {
                    let mut d = Rx {
                        at_ns: 0,
                        len: 0,
                        buf: [0; COMMAND_LEN + 1],
                    };
                    while !done.load(Ordering::Relaxed) {
                        match rx_sock.recv(&mut d.buf) {
                            Ok(n) => {
                                d.at_ns = now_ns();
                                d.len = n;
                                if tx.push(d).is_err() {
                                    overflow.fetch_add(1, Ordering::Relaxed);
                                }
                            }
                            Err(e)
                                if matches!(
                                    e.kind(),
                                    std::io::ErrorKind::WouldBlock
                                        | std::io::ErrorKind::TimedOut
                                        | std::io::ErrorKind::Interrupted
                                        // The bridge is not listening (yet): ICMP for a state.
                                        | std::io::ErrorKind::ConnectionRefused
                                ) => {}
                            Err(e) => return Err(e),
                        }
                    }
                    Ok(())
                })?
        };
        tracing::info!(
            arm = s.arm.name(),
            "device up: {dof} joints at {} Hz, listening on {}, sending to {}; own command timeout {:.1} ms (zero torque); brakes on until the first command",
            s.rate_hz,
            self.listen,
            self.bridge,
            s.plant.command_timeout_s * 1e3
        );
        let mut dev = Device {
            plant,
            dof,
            sock,
            watchdog: Watchdog::new(dof, (s.plant.command_timeout_s * 1e9) as u64, WatchdogAction::Zero, &[]),
            report: DeviceReport::default(),
            sent: [(u64::MAX, 0, true); SENT_RING],
            rtt: Histogram::new(),
            safe_run: false,
        };
        let result = dev.run(s.period_ns(), self.args, self.stop, &mut rx);
        done.store(true, Ordering::Relaxed);
        let joined = receiver.join().map_err(|_| anyhow!("the receiver thread panicked"))?;
        result?;
        joined.context("receiving datagrams")?;
        dev.report.rx_overflow = overflow.load(Ordering::Relaxed);
        Ok(dev.report)
    }
}

struct Device<const N: usize, const P: usize, M: ArmModel<N, P>> {
    plant: Plant<N, P, M>,
    /// The arm's joints, <= N (the rest is padding).
    dof: usize,
    sock: UdpSocket,
    /// The device's own command timeout (zero torque), bridge-kit's state machine.
    watchdog: Watchdog,
    report: DeviceReport,
    /// (seq, sent at, answered) of recent states.
    sent: [(u64, u64, bool); SENT_RING],
    rtt: Histogram,
    safe_run: bool,
}

impl<const N: usize, const P: usize, M: ArmModel<N, P>> Device<N, P, M> {
    fn output(&self) -> VecN<N> {
        pad::<N>(&self.watchdog.output(&self.plant.qd.as_slice()[..self.dof])[..self.dof])
    }

    fn advance(&mut self, from: u64, to: u64, tau: &VecN<N>, max_step_ns: u64) -> Result<(VecN<N>, bool)> {
        let q = self.plant.q;
        let r = self
            .plant
            .advance_ns(to.saturating_sub(from), tau, max_step_ns)
            .map_err(|e| anyhow::anyhow!("device: {e} at q = {:?} under tau = {:?}", q.as_slice(), tau.as_slice()))?;
        Ok((r.applied, r.saturated))
    }

    /// One received datagram: decoded, timed, noted; returns the command if it is to be applied.
    fn received(&mut self, d: &Rx) -> Option<proto::DeviceCommand> {
        let c = match proto::decode_command(&d.buf[..d.len], self.dof) {
            Ok(c) => c,
            Err(m) => {
                self.report.malformed.count(m);
                return None;
            }
        };
        self.report.commands_received += 1;
        let safe = c.flags & command_flags::SAFE != 0;
        if safe {
            self.report.safe_commands += 1;
            let m = c.tau[..self.dof].iter().fold(0.0f64, |m, t| m.max(t.abs()));
            self.report.safe_max_abs_tau = self.report.safe_max_abs_tau.max(m);
            if !self.safe_run {
                // A transition (the bridge's watchdog engaged), not a per-tick event.
                self.safe_run = true;
                self.report.safe_episodes += 1;
                tracing::warn!(
                    "safe commands from the bridge from monotonic_ns={} (its watchdog engaged): tau = {:?}",
                    d.at_ns,
                    &c.tau[..self.dof]
                );
            }
            if self.watchdog.braked() {
                self.report.safe_while_braked += 1;
                return None;
            }
        } else {
            if self.safe_run {
                self.safe_run = false;
                tracing::info!("controller commands again from monotonic_ns={}", d.at_ns);
            }
            let slot = &mut self.sent[(c.state_seq % SENT_RING as u64) as usize];
            if slot.0 == c.state_seq && !slot.2 {
                slot.2 = true;
                self.rtt.record(d.at_ns.saturating_sub(slot.1));
            }
        }
        Some(c)
    }

    fn run(&mut self, period_ns: u64, args: &Args, stop: &StopFlag, rx: &mut rtrb::Consumer<Rx>) -> Result<()> {
        tracing::info!(
            "{}",
            transport::rt::apply_to_current_thread(&transport::rt::RtRequest::default()).line()
        );
        let max_step = period_ns / u64::from(self.plant.substeps.max(1));
        let start = now_ns();
        let end = args.duration.map(|d| start + (d * 1e9) as u64);
        let mut sched = Schedule::starting_at(start + period_ns, period_ns);
        let mut sim_ns = start + period_ns;
        let mut lateness = Histogram::new();
        let mut buf = [0u8; STATE_LEN];
        let mut seq = 0u64;
        let mut applied = VecN::<N>::zeros();
        while !stop.is_set() {
            let wake = sched.wait_with(args.wait);
            lateness.record(wake.now_ns.saturating_sub(wake.deadline_ns));
            if end.is_some_and(|e| wake.now_ns >= e) {
                break;
            }
            let target = wake.deadline_ns;
            if let Some(lost) = transport::clock::skip_stall(&mut sim_ns, target, period_ns) {
                tracing::warn!(
                    "the device lost {:.3} s (machine stall): not integrating the gap",
                    lost as f64 / 1e9
                );
            }
            let mut saturated = false;
            // Each command acts from the instant it arrived, until the next one.
            while let Ok(d) = rx.pop() {
                let Some(c) = self.received(&d) else { continue };
                let at = d.at_ns.clamp(sim_ns, target);
                if !self.watchdog.braked() {
                    let before = self.output();
                    let (a, s) = self.advance(sim_ns, at, &before, max_step)?;
                    (applied, saturated) = (a, saturated || s);
                }
                sim_ns = at;
                self.watchdog.command(d.at_ns, &c.tau);
            }
            self.watchdog.update(wake.now_ns);
            if self.watchdog.braked() {
                sim_ns = target;
            } else {
                let tau = self.output();
                let (a, s) = self.advance(sim_ns, target, &tau, max_step)?;
                (applied, saturated) = (a, saturated || s);
                sim_ns = target;
            }
            let (q, qd) = self.plant.measured();
            let mut flags = proto::state_flags::HAS_MEASURED_TORQUE;
            if self.watchdog.braked() {
                flags |= proto::state_flags::BRAKED;
            } else if self.watchdog.timed_out() {
                flags |= proto::state_flags::DEVICE_TIMEOUT;
            }
            if saturated {
                flags |= proto::state_flags::TORQUE_SATURATED;
            }
            let st = DeviceState {
                seq,
                stamp_ns: sim_ns,
                dof: self.dof as u32,
                flags,
                q: pack::<MAX_DOF>(q.as_slice()),
                qd: pack::<MAX_DOF>(qd.as_slice()),
                tau: pack::<MAX_DOF>(applied.as_slice()),
            };
            proto::encode_state(&st, &mut buf);
            let sent_at = now_ns();
            match self.sock.send(&buf) {
                Ok(_) => self.report.states_sent += 1,
                // The bridge is not there (yet): a real arm keeps its cycle regardless.
                Err(_) => self.report.send_errors += 1,
            }
            self.sent[(seq % SENT_RING as u64) as usize] = (seq, sent_at, false);
            seq += 1;
            if self.report.malformed.has_unlogged() {
                for m in self.report.malformed.take_unlogged() {
                    tracing::warn!(
                        "dropped a datagram from the bridge: {m}; further ones of this kind are counted only"
                    );
                }
            }
        }
        self.report.device_timeouts = self.watchdog.engaged_count();
        self.report.timeout_periods = self.watchdog.timeout_periods();
        self.report.round_trip = self.rtt.percentiles();
        self.report.lateness = lateness.percentiles();
        Ok(())
    }
}
