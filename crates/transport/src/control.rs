//! The local control service `armctl/<instance>/control`: iceoryx2 request-response, a
//! supervisor's `ControlRequest` answered by the controller with one `ControlResponse`
//! (docs/WIRE.md, "Control service"). The controller serves it off its hot path, at the status
//! rate ([`Server::serve`]); `armctl stop`, `armctl resume` and a gateway forwarding a remote
//! stop are clients ([`request`]). Local only: nothing here listens on a network.

use crate::ipc::{peer_state, Endpoint, PeerState, Svc};
use anyhow::{anyhow, bail, Result};
use core::time::Duration;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::request_response::RequestResponseOpenError;
use msgs::{control_command, control_origin, names, ControlRequest, ControlResponse, CONTROL_TEXT_LEN};
use records::{ControlCommand, ControlOutcome, Origin};

/// Requests the controller takes per poll: more wait for the next one (a bounded amount of
/// work off the hot path, whatever clients do).
pub const MAX_PER_POLL: usize = 4;
/// Requests one client may have outstanding (each `request` has one).
const MAX_ACTIVE_PER_CLIENT: usize = 2;
/// Clients at once (CLIs, a gateway).
const MAX_CLIENTS: usize = 8;

type Factory =
    iceoryx2::service::port_factory::request_response::PortFactory<Svc, ControlRequest, (), ControlResponse, ()>;

/// The QoS every side asks for (an opener asking for more than the creator set fails).
macro_rules! qos {
    ($builder:expr) => {
        $builder
            .request_response::<ControlRequest, ControlResponse>()
            .max_servers(1)
            .max_clients(MAX_CLIENTS)
            .max_active_requests_per_client(MAX_ACTIVE_PER_CLIENT)
            .max_response_buffer_size(2)
            .enable_safe_overflow_for_requests(true)
            .enable_safe_overflow_for_responses(true)
    };
}

fn service_name(instance: &str) -> Result<ServiceName> {
    let full = names::service(instance, names::CONTROL);
    full.as_str()
        .try_into()
        .map_err(|e| anyhow!("service name {full}: {e:?}"))
}

/// The controller's side: the one server of its instance's control service.
pub struct Server {
    server: iceoryx2::port::server::Server<Svc, ControlRequest, (), ControlResponse, ()>,
    instance: String,
}

impl Server {
    /// Create the server (a second controller of the instance fails here, as on its publishers).
    pub fn new(ep: &Endpoint) -> Result<Self> {
        let name = service_name(ep.instance())?;
        let factory: Factory = qos!(ep.node().service_builder(&name))
            .open_or_create()
            .map_err(|e| anyhow!("cannot open service {}: {e:?}", name.as_str()))?;
        let server = factory
            .server_builder()
            // A client that does not read its answers never blocks the controller.
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| {
                anyhow!(
                    "cannot serve {}: {e:?} (is another controller running on this instance?)",
                    name.as_str()
                )
            })?;
        Ok(Self {
            server,
            instance: ep.instance().to_string(),
        })
    }

    /// Answer at most [`MAX_PER_POLL`] queued requests with `answer`'s response (one each);
    /// returns how many. Never blocks: nothing queued is a `receive` that finds nothing.
    pub fn serve(&self, mut answer: impl FnMut(&ControlRequest) -> ControlResponse) -> Result<usize> {
        let mut n = 0;
        while n < MAX_PER_POLL {
            let Some(active) = self
                .server
                .receive()
                .map_err(|e| anyhow!("control service of {}: receive: {e:?}", self.instance))?
            else {
                break;
            };
            let response = answer(active.payload());
            // A client gone before its answer is not the controller's fault.
            if let Err(e) = active.send_copy(response) {
                tracing::debug!("control answer not delivered: {e:?}");
            }
            n += 1;
        }
        Ok(n)
    }
}

/// The wire value of a command.
pub fn command_code(cmd: ControlCommand) -> u32 {
    match cmd {
        ControlCommand::Stop => control_command::STOP,
        ControlCommand::Resume => control_command::RESUME,
        ControlCommand::Query => control_command::QUERY,
    }
}

/// The command of a wire value.
pub fn command_of(code: u32) -> Option<ControlCommand> {
    match code {
        control_command::STOP => Some(ControlCommand::Stop),
        control_command::RESUME => Some(ControlCommand::Resume),
        control_command::QUERY => Some(ControlCommand::Query),
        _ => None,
    }
}

/// The wire value of an origin.
pub fn origin_code(origin: Origin) -> u32 {
    match origin {
        Origin::Local => control_origin::LOCAL,
        Origin::Remote => control_origin::REMOTE,
    }
}

/// The origin of a wire value.
pub fn origin_of(code: u32) -> Option<Origin> {
    match code {
        control_origin::LOCAL => Some(Origin::Local),
        control_origin::REMOTE => Some(Origin::Remote),
        _ => None,
    }
}

/// Ask the controller of `instance` to carry out `cmd` and wait up to `timeout` for its answer.
/// Errors (no answer): no controller on the instance, or none answered in time, each naming the
/// instance. A refusal is an answer: `Ok` with `accepted: false`.
pub fn request(
    instance: &str,
    cmd: ControlCommand,
    origin: Origin,
    reason: &str,
    timeout: Duration,
) -> Result<ControlOutcome> {
    names::validate_instance(instance).map_err(|e| anyhow!(e))?;
    if reason.len() > CONTROL_TEXT_LEN {
        bail!(
            "the reason is {} bytes long, the control service carries at most {CONTROL_TEXT_LEN}",
            reason.len()
        );
    }
    match peer_state(instance, "controller")? {
        PeerState::Alive => {}
        PeerState::Absent => bail!("no controller on instance {instance}"),
        PeerState::Dead => bail!("no controller on instance {instance} (its controller process died)"),
    }
    let ep = Endpoint::new(instance, &format!("control-{}", std::process::id()))?;
    let name = service_name(instance)?;
    let factory: Factory = match qos!(ep.node().service_builder(&name)).open() {
        Ok(f) => f,
        Err(RequestResponseOpenError::DoesNotExist) => {
            bail!("no controller on instance {instance} (it serves no control service: an older controller?)")
        }
        Err(e) => bail!("cannot open {}: {e:?}", name.as_str()),
    };
    let client = factory
        .client_builder()
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(|e| anyhow!("cannot open a client of {}: {e:?}", name.as_str()))?;
    let pending = client
        .send_copy(ControlRequest {
            stamp_ns: crate::clock::now_ns(),
            command: command_code(cmd),
            origin: origin_code(origin),
            reason: msgs::text_field(reason),
        })
        .map_err(|e| anyhow!("cannot send the request to {}: {e:?}", name.as_str()))?;
    if pending.number_of_server_connections() == 0 {
        bail!("no controller on instance {instance} (nothing serves its control service)");
    }
    let t0 = std::time::Instant::now();
    loop {
        if let Some(r) = pending
            .receive()
            .map_err(|e| anyhow!("control service of {instance}: receive: {e:?}"))?
        {
            return Ok(outcome(instance, cmd, &r));
        }
        if t0.elapsed() >= timeout {
            bail!(
                "no controller answered on instance {instance} within {:.1} s",
                timeout.as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The record of an answer.
pub fn outcome(instance: &str, cmd: ControlCommand, r: &ControlResponse) -> ControlOutcome {
    let safe = r.safe != 0;
    ControlOutcome {
        instance: instance.to_string(),
        command: command_of(r.command).unwrap_or(cmd),
        accepted: r.accepted != 0,
        message: msgs::field_text(&r.message),
        safe,
        safe_reason: safe.then(|| {
            arm_core::safety::SafeReason::from_wire(r.safe_reason)
                .map_or_else(|| format!("reason {}", r.safe_reason), |s| s.name().to_string())
        }),
        t: r.t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn instance(tag: &str) -> String {
        format!("control-{tag}-{}", std::process::id())
    }

    #[test]
    fn a_request_gets_the_server_s_answer_and_no_server_is_a_clear_error() {
        let inst = instance("rr");
        let err = request(
            &inst,
            ControlCommand::Query,
            Origin::Local,
            "",
            Duration::from_millis(200),
        )
        .unwrap_err();
        assert_eq!(err.to_string(), format!("no controller on instance {inst}"));
        // A controller node that serves: a thread answers each request with its command echoed.
        let ep = Endpoint::new(&inst, "controller").unwrap();
        let server = Server::new(&ep).unwrap();
        assert!(Server::new(&ep).is_err(), "one server per instance");
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        let inst2 = inst.clone();
        let client = std::thread::spawn(move || {
            let r = request(
                &inst2,
                ControlCommand::Stop,
                Origin::Remote,
                "maintenance",
                Duration::from_secs(10),
            );
            done_tx.send(()).unwrap();
            r
        });
        let mut seen = Vec::new();
        while done_rx.try_recv().is_err() {
            server
                .serve(|req| {
                    seen.push((req.command, req.origin, msgs::field_text(&req.reason)));
                    ControlResponse {
                        t: 1.5,
                        command: req.command,
                        accepted: 1,
                        safe: 1,
                        safe_reason: arm_core::safety::SafeReason::OperatorStop as u32,
                        message: msgs::text_field("stopped"),
                        ..Default::default()
                    }
                })
                .unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
        let got = client.join().unwrap().unwrap();
        assert_eq!(
            seen,
            [(control_command::STOP, control_origin::REMOTE, "maintenance".to_string())]
        );
        assert_eq!(
            (
                got.accepted,
                got.safe,
                got.safe_reason.as_deref(),
                got.t,
                got.message.as_str()
            ),
            (true, true, Some("operator stop"), 1.5, "stopped")
        );
        // Served but never answered: the timeout names the instance.
        let err = request(
            &inst,
            ControlCommand::Query,
            Origin::Local,
            "",
            Duration::from_millis(100),
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            format!("no controller answered on instance {inst} within 0.1 s")
        );
        let long = "x".repeat(CONTROL_TEXT_LEN + 1);
        assert!(request(
            &inst,
            ControlCommand::Stop,
            Origin::Local,
            &long,
            Duration::from_millis(1)
        )
        .is_err());
    }
}
