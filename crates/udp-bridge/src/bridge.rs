//! udp-bridge: the plant side of the shared-memory contract (via bridge-kit) on one end, an arm
//! speaking the UDP protocol of docs/UDP.md on the other.
//!
//! Each device state datagram becomes a JointState (the bridge's own seq, +1 per message,
//! stamped with CLOCK_MONOTONIC at receipt); each valid TorqueCommand becomes a command datagram
//! answering the device state it was computed from. The command watchdog lives here: without a
//! valid command for the scenario's timeout, the bridge answers each device state with the
//! watchdog torque, flagged SAFE. A device that stops sending is not papered over: no datagram,
//! no JointState, and the controller's stale-state safety takes over.

use crate::proto::{self, command_flags, DeviceCommand, DeviceState, MalformedCounts, COMMAND_LEN, MAX_LEN};
use anyhow::{bail, Context, Result};
use bridge_kit::{PlantSide, Transition};
use clap::Parser;
use msgs::{state_flags, JointState};
use std::io::ErrorKind;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use transport::clock::now_ns;
use transport::process::{init_logging, StopFlag, EXIT_CONFIG};

#[derive(Debug, Parser)]
#[command(
    version,
    name = "udp-bridge",
    about = "Bridge between the armctl wire contract and an arm speaking UDP"
)]
#[command(group = clap::ArgGroup::new("input").required(true).args(["config", "plant"]))]
pub struct Args {
    /// Scenario file (TOML): its plant's part (the arm's DOF, model, rate and timeouts: the
    /// handshake).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Plant description file (TOML), in place of --config.
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Instance name: services live under armctl/<instance>/.
    #[arg(long, default_value = "default", value_parser = transport::process::instance_name)]
    pub instance: String,
    /// The device's address, HOST:PORT (commands go there; datagrams from elsewhere are ignored).
    #[arg(long)]
    pub device: String,
    /// Local address to receive the device's states on, HOST:PORT.
    #[arg(long)]
    pub listen: String,
    /// Run length in seconds (wall); without it, until SIGINT/SIGTERM.
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub duration: Option<f64>,
    /// No state from the device for this long: log it and count it, ms [default: the scenario's
    /// plant.command_timeout_ms].
    #[arg(long, value_parser = transport::process::positive_seconds)]
    pub device_timeout_ms: Option<f64>,
    /// Receive timeout, us: how often queued commands are looked for between two device states
    /// [default: a quarter period]. The controller does not signal its real-time commands, so
    /// this bounds how long one waits for forwarding; shorter costs more wake-ups (never a spin).
    #[arg(long, value_parser = clap::value_parser!(u64).range(10..=1_000_000))]
    pub poll_us: Option<u64>,
}

/// Entry point with an explicit command line (the first item is the program name).
pub fn main_with(argv: impl IntoIterator<Item = std::ffi::OsString>) -> ExitCode {
    let args = Args::parse_from(argv);
    init_logging("udp-bridge");
    let loaded = scenario::load_plant_given(args.plant.as_deref(), args.config.as_deref());
    let plant = match loaded {
        Ok(p) => p,
        Err(e) => {
            eprintln!("udp-bridge: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    let (device, listen) = match (resolve("--device", &args.device), resolve("--listen", &args.listen)) {
        (Ok(d), Ok(l)) => (d, l),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("udp-bridge: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    let stop = match transport::process::stop_flag_or_exit("udp-bridge") {
        Ok(s) => s,
        Err(code) => return code,
    };
    transport::process::finish("udp-bridge", run(&plant, &args, device, listen, &stop))
}

/// HOST:PORT to one socket address, or an error naming the option.
pub fn resolve(option: &str, s: &str) -> Result<SocketAddr, String> {
    let mut it = s
        .to_socket_addrs()
        .map_err(|e| format!("{option} {s:?}: not a HOST:PORT address ({e})"))?;
    it.next()
        .ok_or_else(|| format!("{option} {s:?}: resolves to no address"))
}

/// What one bridge run did.
#[derive(Debug, Default)]
pub struct BridgeSummary {
    pub states_received: u64,
    pub states_published: u64,
    pub malformed: MalformedCounts,
    /// Duplicated or reordered device states (seq not above the last one), dropped.
    pub out_of_order: u64,
    /// States that were already superseded by a newer queued one when the bridge read them
    /// (after a stall of the bridge): dropped, only the newest is published, stamped now.
    pub superseded: u64,
    pub commands_forwarded: u64,
    pub commands_rejected: u64,
    /// Valid commands answering a state no longer in the seq map (older than its ring).
    pub commands_unmapped: u64,
    pub safe_commands: u64,
    pub watchdog_engaged: u64,
    pub device_silences: u64,
    pub device_restarts: u64,
    pub send_errors: u64,
    pub timing: String,
}

impl std::fmt::Display for BridgeSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "bridge done: {} device states received, {} published, {} malformed datagrams, {} out of order, {} superseded; {} commands forwarded ({} rejected, {} unmapped), {} safe commands, watchdog engaged {} times; device silent {} times, restarted {} times; {} send errors; bridge {}",
            self.states_received,
            self.states_published,
            self.malformed.total(),
            self.out_of_order,
            self.superseded,
            self.commands_forwarded,
            self.commands_rejected,
            self.commands_unmapped,
            self.safe_commands,
            self.watchdog_engaged,
            self.device_silences,
            self.device_restarts,
            self.send_errors,
            self.timing
        )?;
        for (k, n) in self.malformed.by_kind().filter(|(_, n)| *n > 0) {
            write!(f, "; malformed {k}: {n}")?;
        }
        Ok(())
    }
}

/// JointState seq -> device seq, for the states a command may still answer. A power of two
/// larger than max_command_age at any sensible rate (1 s at 1 kHz); a command answering an
/// older state is too old anyway.
const SEQ_MAP: usize = 1024;

/// The device side of the bridge: where its states come from, what it was last heard saying.
struct Device {
    sock: UdpSocket,
    dof: usize,
    /// Seq and receipt time of the last state accepted.
    last: Option<(u64, u64)>,
    silent: bool,
    timeout_ns: u64,
    cmd_seq: u64,
    buf: [u8; COMMAND_LEN],
}

impl Device {
    /// Send one command datagram; a failure (the device's port closed: ECONNREFUSED) is
    /// counted, not fatal: the device may come back.
    #[inline]
    fn send(&mut self, state_seq: u64, flags: u32, tau: &[f64; msgs::MAX_DOF], sum: &mut BridgeSummary) -> bool {
        let c = DeviceCommand {
            seq: self.cmd_seq,
            state_seq,
            dof: self.dof as u32,
            flags,
            tau: *tau,
        };
        proto::encode_command(&c, &mut self.buf);
        match self.sock.send(&self.buf) {
            Ok(_) => {
                self.cmd_seq += 1;
                true
            }
            Err(_) => {
                sum.send_errors += 1;
                false
            }
        }
    }
}

pub fn run(
    s: &scenario::PlantDescription,
    a: &Args,
    device: SocketAddr,
    listen: SocketAddr,
    stop: &StopFlag,
) -> Result<BridgeSummary> {
    let dof = s.dof();
    let period_ns = s.period_ns();
    let sock = UdpSocket::bind(listen).with_context(|| format!("cannot bind --listen {listen}"))?;
    // Connected: the kernel drops datagrams from anyone but the device.
    sock.connect(device)
        .with_context(|| format!("cannot set the device address --device {device}"))?;
    let poll = Duration::from_micros(a.poll_us.unwrap_or(period_ns.div_ceil(4000).max(10)));
    // The wait is ppoll's (ns resolution, hrtimer): SO_RCVTIMEO counts in jiffies, so a 250 us
    // receive timeout would really be 1 to 4 ms.
    sock.set_nonblocking(true)?;
    let timeout_ns = match a.device_timeout_ms {
        Some(ms) => (ms * 1e6) as u64,
        None => (s.plant.command_timeout_s * 1e9) as u64,
    };
    let mut side = PlantSide::from_plant(&a.instance, "plant", s)?;
    side.announce()?;
    tracing::info!(
        instance = %a.instance,
        arm = s.arm.name(),
        "bridge up: device {device}, listening on {listen}, {dof} joints at {} Hz; watchdog {:?} after {:.1} ms; device silent after {:.1} ms; receive timeout {} us",
        s.rate_hz,
        s.plant.watchdog,
        s.plant.command_timeout_s * 1e3,
        timeout_ns as f64 / 1e6,
        poll.as_micros()
    );
    let mut dev = Device {
        sock,
        dof,
        last: None,
        silent: false,
        timeout_ns,
        cmd_seq: 0,
        buf: [0; COMMAND_LEN],
    };
    let mut sum = BridgeSummary::default();
    let mut map = [(u64::MAX, 0u64); SEQ_MAP];
    let mut buf = [0u8; MAX_LEN + 1];
    let mut logged_refused = false;
    let start = now_ns();
    let end = a.duration.map(|d| start + (d * 1e9) as u64);
    tracing::info!("waiting for the device's first state");
    tracing::info!(
        "{}",
        transport::rt::apply_to_current_thread(&transport::rt::RtRequest::default()).line()
    );
    // A forwarded command was clipped at the announced tau_max since the last state.
    let mut clipped_since_state = false;
    // Fetched once: iceoryx2 takes a lock to hand the descriptor out.
    let commands_fd = side.ports.command.notification_fd();
    while !stop.is_set() {
        // Wake on a device datagram or on a command (the controller notifies each one), so a
        // command is forwarded the moment it is published; `poll` bounds the wait.
        wait_readable(&dev.sock, commands_fd, poll)?;
        side.ports.command.clear_notifications()?;
        // Drain the socket: after a stall of the bridge several states may be queued; only the
        // newest is published (stamped now, it is at most a period old), the others are counted.
        let mut state = None;
        loop {
            match dev.sock.recv(&mut buf) {
                Ok(n) => match proto::decode_state(&buf[..n], dof) {
                    Ok(ds) => sum.superseded += u64::from(state.replace(ds).is_some()),
                    Err(m) => sum.malformed.count(m),
                },
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) =>
                {
                    break
                }
                // ICMP errors for an earlier command: the device is not listening or not
                // reachable (powered off, unplugged). It may come back: count, never exit.
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::ConnectionRefused
                            | ErrorKind::HostUnreachable
                            | ErrorKind::NetworkUnreachable
                            | ErrorKind::ConnectionReset
                    ) =>
                {
                    if !logged_refused {
                        tracing::warn!("device {device} unreachable ({e}); counting send errors until it answers");
                        logged_refused = true;
                    }
                    break;
                }
                Err(e) => bail!("receiving from the device {device}: {e}"),
            }
        }
        let now = now_ns();
        if end.is_some_and(|e| now >= e) {
            break;
        }
        if let Some(ds) = state {
            let prev = dev.last.filter(|_| !dev.silent);
            state = accept(&mut dev, &mut sum, ds, now);
            if let (Some(_), Some((_, t))) = (state, prev) {
                // The bridge's "lateness": how much later than one period after the previous
                // state this one arrived.
                side.stats
                    .lateness
                    .record(now.saturating_sub(t).saturating_sub(period_ns));
            }
        }
        // Commands: forwarded as soon as the bridge sees them, answering the device's seq, and
        // never beyond the torque limit the bridge announced.
        for c in side.poll_commands()?.iter() {
            let (js_seq, dev_seq) = map[(c.state_seq % SEQ_MAP as u64) as usize];
            if js_seq != c.state_seq {
                sum.commands_unmapped += 1;
                continue;
            }
            let (tau, clipped) = side.saturate(&c.tau);
            clipped_since_state |= clipped;
            if dev.send(dev_seq, 0, &tau, &mut sum) {
                sum.commands_forwarded += 1;
                side.take(c, now_ns());
            }
        }
        if let Some(ds) = state {
            // One device state = one period of the watchdog.
            let ended = side.update_watchdog(now) == Some(Transition::Ended);
            let mut flags = side.watchdog.state_flags();
            if std::mem::take(&mut clipped_since_state) {
                flags |= state_flags::TORQUE_SATURATED;
            }
            if ds.flags & proto::state_flags::HAS_MEASURED_TORQUE != 0 {
                flags |= state_flags::HAS_MEASURED_TORQUE;
            }
            if ds.flags & (proto::state_flags::DEVICE_TIMEOUT | proto::state_flags::BRAKED) != 0 {
                flags |= state_flags::COMMAND_TIMEOUT;
            }
            if ds.flags & proto::state_flags::TORQUE_SATURATED != 0 {
                flags |= state_flags::TORQUE_SATURATED;
            }
            // Stamped at receipt: the device's clock is not the contract's (see docs/UDP.md).
            let js = JointState {
                seq: 0,
                stamp_ns: now,
                dof: dof as u32,
                flags,
                q: ds.q,
                qd: ds.qd,
                tau_measured: if ds.flags & proto::state_flags::HAS_MEASURED_TORQUE != 0 {
                    ds.tau
                } else {
                    [0.0; msgs::MAX_DOF]
                },
            };
            let seq = side.publish(js)?;
            map[(seq % SEQ_MAP as u64) as usize] = (seq, ds.seq);
            sum.states_published += 1;
            if ended {
                // The controller ended its run (FINAL): the arm gets zero torque at once rather
                // than its last command until its own timeout.
                sum.safe_commands += u64::from(dev.send(ds.seq, command_flags::SAFE, &[0.0; msgs::MAX_DOF], &mut sum));
            } else if side.watchdog.timed_out() && !side.watchdog.braked() {
                let (tau, _) = side.saturate(&side.watchdog.safe_torque(&ds.qd[..dof]));
                sum.safe_commands += u64::from(dev.send(ds.seq, command_flags::SAFE, &tau, &mut sum));
            }
        } else {
            // No states to publish (device silent or not up yet): the handshake and the timing
            // report still go out, so a controller can attach and monitors see the counters.
            side.report_if_due(now)?;
        }
        if state.is_none() && !dev.silent && dev.last.is_some_and(|(_, t)| now.saturating_sub(t) > dev.timeout_ns) {
            // A transition: logged once per silence.
            dev.silent = true;
            sum.device_silences += 1;
            tracing::warn!(
                "device silent at monotonic_ns={now}: no state for {:.1} ms; not publishing joint states (the controller's stale-state safety takes over)",
                dev.timeout_ns as f64 / 1e6
            );
        }
        if sum.malformed.has_unlogged() {
            for m in sum.malformed.take_unlogged() {
                tracing::warn!("dropped a datagram from the device: {m}; further ones of this kind are counted only");
            }
        }
    }
    if let Some((seq, _)) = dev.last.filter(|_| !side.watchdog.braked()) {
        // Leaving: the device gets a safe zero command rather than its last torque.
        sum.safe_commands += u64::from(dev.send(seq, command_flags::SAFE, &[0.0; msgs::MAX_DOF], &mut sum));
    }
    side.finish();
    sum.commands_rejected = side.check.rejected();
    sum.watchdog_engaged = side.watchdog.engaged_count();
    sum.timing = format!(
        "state receipt -> command sent {}",
        side.stats.line().replace("sensor-to-actuation ", "")
    );
    Ok(sum)
}

/// Block until the socket has a datagram, `commands` (a notification descriptor) is readable,
/// or `timeout` passes (a signal also ends the wait).
#[inline]
fn wait_readable(sock: &UdpSocket, commands: std::os::fd::RawFd, timeout: Duration) -> Result<()> {
    use std::os::fd::AsRawFd;
    let pfd = |fd| libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let mut fds = [pfd(sock.as_raw_fd()), pfd(commands)];
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: two valid pollfds, a valid timespec, no signal mask change (null).
    let rc = unsafe { libc::ppoll(fds.as_mut_ptr(), 2, &ts, std::ptr::null()) };
    if rc < 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() != ErrorKind::Interrupted {
            bail!("waiting for the device's datagrams: {e}");
        }
    }
    Ok(())
}

/// Sequence bookkeeping for a decoded state: drop duplicates and reordered ones, notice a device
/// that returns from silence (and one that restarted, its seq starting over).
#[inline]
fn accept(dev: &mut Device, sum: &mut BridgeSummary, ds: DeviceState, now: u64) -> Option<DeviceState> {
    sum.states_received += 1;
    if let Some((last, _)) = dev.last {
        if ds.seq <= last && !dev.silent {
            sum.out_of_order += 1;
            return None;
        }
        if dev.silent {
            if ds.seq <= last {
                sum.device_restarts += 1;
                tracing::warn!(
                    "device back at monotonic_ns={now}: restarted (seq {} after {last}); publishing joint states again",
                    ds.seq
                );
            } else {
                tracing::info!(
                    "device back at monotonic_ns={now}: seq {} after {last}; publishing joint states again",
                    ds.seq
                );
            }
            dev.silent = false;
        }
    } else {
        tracing::info!("device up at monotonic_ns={now}: first state seq {}", ds.seq);
    }
    dev.last = Some((ds.seq, now));
    Some(ds)
}
