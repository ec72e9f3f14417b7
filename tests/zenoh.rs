//! The zenoh gateway across processes, on 127.0.0.1 TCP with explicit endpoints (no multicast):
//! instances of plant-sim-node + controller-node, `armctl gateway`s, and remote clients
//! (`armctl list/status/stop --zenoh`, `remote::RemoteSource`). Every child is killed when a
//! test ends, also when it fails (`Children`).

mod common;

use common::*;
use recording::{Interest, Presence, Source, Wire};
use serde_json::Value;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const CFG: &str = "lewis_slotine_li.toml";

/// Children killed (SIGKILL) on drop.
#[derive(Default)]
struct Children(Vec<(String, Child)>);

impl Children {
    fn add(&mut self, name: &str, c: Child) {
        self.0.push((name.to_string(), c));
    }
    fn take(&mut self, name: &str) -> Child {
        let k = self
            .0
            .iter()
            .position(|(n, _)| n == name)
            .expect("a child of that name");
        self.0.remove(k).1
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for (_, c) in &mut self.0 {
            kill9(c);
        }
    }
}

/// A free TCP port on 127.0.0.1 (bound once, then released for the gateway).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn tcp(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A plant and a controller of `inst`, real time, 60 s.
fn start_instance(ch: &mut Children, inst: &str) {
    let cfg = scenario(CFG);
    let cfg = cfg.to_str().unwrap();
    ch.add(
        &format!("{inst}-plant"),
        spawn(PLANT, &["--config", cfg, "--instance", inst]),
    );
    ch.add(
        &format!("{inst}-controller"),
        spawn(CONTROLLER, &["--config", cfg, "--instance", inst, "--duration", "60"]),
    );
    wait_alive(inst, "controller");
}

fn gateway(inst: &str, host: &str, extra: &[&str]) -> Child {
    Command::new(ARMCTL)
        .args(["gateway", "--instance", inst, "--host", host])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn armctl(args: &[&str]) -> Output {
    Command::new(ARMCTL).args(args).output().unwrap()
}

/// `armctl list --zenoh E --json`, by instance name.
fn remote_list(endpoint: &str) -> Vec<Value> {
    let o = armctl(&["list", "--zenoh", endpoint, "--json", "--timeout", "1"]);
    assert!(o.status.success(), "{}", text(&o));
    serde_json::from_slice::<Vec<Value>>(&o.stdout).unwrap_or_else(|e| panic!("{e}\n{}", text(&o)))
}

fn listed<'a>(l: &'a [Value], inst: &str) -> Option<&'a Value> {
    l.iter().find(|v| v["instance"] == inst)
}

#[test]
fn two_gateways_one_remote_list_a_remote_source_and_a_gateway_killed_and_restarted() {
    let (a, b) = (instance("zenoh-a"), instance("zenoh-b"));
    let mut ch = Children::default();
    start_instance(&mut ch, &a);
    start_instance(&mut ch, &b);
    let (pa, pb) = (free_port(), free_port());
    ch.add("gw-a", gateway(&a, "host-a", &["--zenoh-listen", &tcp(pa)]));
    let gw_b_args = ["--zenoh-listen".to_string(), tcp(pb), "--zenoh".into(), tcp(pa)];
    let gw_b_args: Vec<&str> = gw_b_args.iter().map(String::as_str).collect();
    ch.add("gw-b", gateway(&b, "host-b", &gw_b_args));

    // One client, connected to gateway A only, sees both arms with their host, law and state.
    let both = poll(30.0, || {
        let l = remote_list(&tcp(pa));
        let ok = [(&a, "host-a"), (&b, "host-b")].iter().all(|(i, h)| {
            listed(&l, i)
                .is_some_and(|v| v["host"] == *h && v["state"] == "running" && v["registry"]["law"] == "slotine_li")
        });
        ok.then_some(l)
    });
    assert!(
        both.is_some(),
        "the remote list never showed both instances running: {:#?}",
        remote_list(&tcp(pa))
    );
    let table = armctl(&["list", "--zenoh", &tcp(pa)]);
    let table = String::from_utf8_lossy(&table.stdout).to_string();
    assert!(table.starts_with("HOST"), "{table}");
    assert!(
        table
            .lines()
            .any(|l| l.starts_with("host-b") && l.contains(&b) && l.contains("slotine_li")),
        "{table}"
    );

    // A remote source of instance B through gateway A's endpoint: every joint state in seq
    // order, nothing dropped upstream, the registry entry from the snapshot.
    let args = remote::ZenohArgs {
        connect: vec![tcp(pa)],
        ..Default::default()
    };
    let mut src = remote::RemoteSource::new(&args, &b, Interest::ALL).expect("a remote source of B");
    assert_eq!(src.host(), "host-b");
    assert_eq!(src.presence("controller"), Presence::Alive);
    assert_eq!(src.info().map(|i| i.law), Some("slotine_li".to_string()));
    assert!(src.scenario_text().is_some_and(|t| t.contains("slotine_li")));
    src.attach().unwrap();
    let mut seqs = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        src.drain(&mut |m| {
            if let Wire::JointState(js) = m.wire {
                seqs.push(js.seq);
            }
        })
        .unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(seqs.len() > 1000, "only {} joint states in 3 s", seqs.len());
    let gaps: u64 = seqs
        .windows(2)
        .map(|w| {
            assert!(w[1] > w[0], "joint states out of order: {} then {}", w[0], w[1]);
            w[1] - w[0] - 1
        })
        .sum();
    let up = src.upstream();
    assert_eq!(up.dropped[0], 0, "{up:?}");
    assert_eq!(
        gaps,
        0,
        "{gaps} joint states missing in {} (upstream {up:?})",
        seqs.len()
    );
    drop(src);

    // `armctl record --zenoh` of instance A, through gateway B's endpoint: a file that
    // recording::read opens, its joint states in seq order with no gap.
    let dir = out_dir("zenoh-record");
    let file = dir.join("a.mcap");
    let o = armctl(&[
        "record",
        "--zenoh",
        &tcp(pb),
        "--instance",
        &a,
        "--out",
        file.to_str().unwrap(),
        "--duration",
        "2",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let rec = recording::read(&file).unwrap_or_else(|e| panic!("{e:#}"));
    let js: Vec<u64> = rec.of(msgs::names::JOINT_STATE).filter_map(|m| m.wire.seq()).collect();
    assert!(js.len() > 1000, "{} joint states in a 2 s remote recording", js.len());
    assert!(
        js.windows(2).all(|w| w[1] > w[0]),
        "joint states out of order in the recording"
    );
    // Over a link, zenoh may drop under congestion (its documented default for data): the
    // promise is that the recording knows what it did not get. Every gap is counted as lost in
    // its recorder_end report, and on loopback there are few.
    let gaps: u64 = js.windows(2).map(|w| w[1] - w[0] - 1).sum();
    let end: serde_json::Value =
        serde_json::from_str(rec.meta("recorder_end", "json").expect("recorder_end json")).unwrap();
    let lost: u64 = ["lost_in_transport", "lost_upstream", "lost_in_queue"]
        .iter()
        .map(|k| end["counts"][k][msgs::names::JOINT_STATE].as_u64().unwrap_or(0))
        .sum();
    assert_eq!(gaps, lost, "gaps in the recording vs what it counts as lost: {end}");
    assert!(
        gaps * 100 <= js.len() as u64,
        "{gaps} of {} joint states lost on loopback",
        js.len()
    );

    // Gateway B killed: its token goes, the list follows; restarted: it is back.
    kill9(&mut ch.take("gw-b"));
    let gone = poll(20.0, || listed(&remote_list(&tcp(pa)), &b).is_none().then_some(()));
    assert!(gone.is_some(), "instance B stayed listed after its gateway was killed");
    assert!(listed(&remote_list(&tcp(pa)), &a).is_some());
    ch.add("gw-b", gateway(&b, "host-b", &gw_b_args));
    let back = poll(30.0, || {
        listed(&remote_list(&tcp(pa)), &b).and_then(|v| (v["state"] == "running").then_some(()))
    });
    assert!(
        back.is_some(),
        "instance B did not come back after its gateway restarted"
    );
    let mut gw = ch.take("gw-b");
    let summary = term(&mut gw);
    assert!(
        summary.contains("forwarded") && summary.contains("dropped 0"),
        "{summary}"
    );
}

#[test]
fn a_late_client_gets_the_snapshot_and_remote_stop_needs_the_flag() {
    let inst = instance("zenoh-stop");
    let mut ch = Children::default();
    start_instance(&mut ch, &inst);
    let p = free_port();
    let e = tcp(p);

    // Without access control or TLS, --allow-remote-stop is refused at start (bad input).
    let o = Command::new(ARMCTL)
        .args([
            "gateway",
            "--instance",
            &inst,
            "--zenoh-listen",
            &e,
            "--allow-remote-stop",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("access control"),
        "{}",
        text(&o)
    );

    ch.add("gw", gateway(&inst, "host-s", &["--zenoh-listen", &e]));
    // The client connects seconds after the gateway announced itself: the snapshot is a query,
    // so it still gets the instance's registry entry and newest status.
    std::thread::sleep(Duration::from_secs(2));
    let snap = poll(20.0, || {
        let o = armctl(&["status", "--zenoh", &e, "--instance", &inst, "--json"]);
        o.status
            .success()
            .then(|| serde_json::from_slice::<Value>(&o.stdout).unwrap())
    })
    .expect("remote status never answered");
    assert_eq!(snap["host"], "host-s");
    assert_eq!(snap["registry"]["law"], "slotine_li", "{snap:#}");
    assert_eq!(snap["status"]["safe"], false, "{snap:#}");
    assert_eq!(snap["gateway"]["allow_remote_stop"], false);

    // Refused: exit 1 with the gateway's words, and the controller runs on.
    let o = armctl(&["stop", "--zenoh", &e, "--instance", &inst, "--reason", "test"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("remote stop is not allowed"), "{}", text(&o));
    let snap: Value =
        serde_json::from_slice(&armctl(&["status", "--zenoh", &e, "--instance", &inst, "--json"]).stdout).unwrap();
    assert_eq!(snap["status"]["safe"], false, "{snap:#}");

    // Honoured with --allow-remote-stop and an access-control configuration.
    kill9(&mut ch.take("gw"));
    let acl = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/zenoh/acl-loopback.json5");
    let acl = acl.to_str().unwrap();
    let p2 = free_port();
    let e2 = tcp(p2);
    ch.add(
        "gw",
        gateway(
            &inst,
            "host-s",
            &["--zenoh-config", acl, "--zenoh-listen", &e2, "--allow-remote-stop"],
        ),
    );
    let stopped = poll(20.0, || {
        let o = armctl(&[
            "stop",
            "--zenoh",
            &e2,
            "--instance",
            &inst,
            "--reason",
            "test",
            "--json",
        ]);
        o.status
            .success()
            .then(|| serde_json::from_slice::<Value>(&o.stdout).unwrap())
    })
    .expect("remote stop was never accepted");
    assert_eq!(stopped["accepted"], true, "{stopped:#}");
    assert_eq!(stopped["safe"], true, "{stopped:#}");
    assert_eq!(stopped["safe_reason"], "operator stop", "{stopped:#}");
    let safe = poll(10.0, || {
        let o = armctl(&["status", "--zenoh", &e2, "--instance", &inst, "--json"]);
        let v: Value = serde_json::from_slice(&o.stdout).ok()?;
        (v["status"]["safe_reason"] == "operator stop").then_some(v)
    });
    assert!(safe.is_some(), "the controller's status never showed the operator stop");
}

#[test]
fn a_decimating_gateway_sends_states_at_its_rate_counts_the_rest_and_serves_json_with_names() {
    let inst = instance("zenoh-dec");
    let mut ch = Children::default();
    start_instance(&mut ch, &inst);
    let port = free_port();
    ch.add(
        "gw",
        gateway(&inst, "host-d", &["--zenoh-listen", &tcp(port), "--state-rate", "100"]),
    );
    let args = remote::ZenohArgs {
        connect: vec![tcp(port)],
        ..Default::default()
    };
    let mut src = poll(30.0, || remote::RemoteSource::new(&args, &inst, Interest::ALL).ok())
        .expect("a remote source of the decimating gateway");
    src.attach().unwrap();
    // The JSON variant of the status, by an outside zenoh subscriber of its key.
    let session = args.open().unwrap();
    use zenoh::Wait;
    let json_sub = session
        .declare_subscriber(remote::keys::json("host-d", &inst, msgs::names::CONTROLLER_STATUS))
        .wait()
        .unwrap();
    let mut seqs = Vec::new();
    let mut statuses = 0;
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        src.drain(&mut |m| match m.wire {
            Wire::JointState(js) => seqs.push(js.seq),
            Wire::ControllerStatus(_) => statuses += 1,
            _ => {}
        })
        .unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let secs = t0.elapsed().as_secs_f64();
    let up = src.upstream();
    let gaps: u64 = seqs.windows(2).map(|w| w[1] - w[0] - 1).sum();
    eprintln!(
        "--state-rate 100: {} joint states in {secs:.1} s, {statuses} statuses; gaps {gaps}, decimated upstream {}",
        seqs.len(),
        up.decimated[0]
    );
    // 100 Hz of a 1 kHz stream (loose: the machine stalls, and the first drain comes late).
    let rate = seqs.len() as f64 / secs;
    assert!((50.0..150.0).contains(&rate), "{rate:.0} joint states/s");
    // Every gap is a decimated state, not a loss: the attachments' counts say so (up to the
    // messages still in flight when the counts were read).
    assert_eq!(up.dropped[0], 0, "{up:?}");
    assert!(
        gaps.abs_diff(up.decimated[0]) <= 50,
        "gaps {gaps} vs decimated {}",
        up.decimated[0]
    );
    // The low-rate streams are not decimated: the status comes at its 50 Hz.
    assert!(statuses as f64 / secs > 25.0, "{statuses} statuses in {secs:.1} s");
    // The newest JSON status: the gateway names the fields from the registry entry it reads
    // every 250 ms, so the statuses of a controller's first moments may carry generic names.
    let mut sample = json_sub
        .recv_timeout(Duration::from_secs(10))
        .ok()
        .flatten()
        .expect("a JSON status from the gateway");
    while let Ok(Some(s)) = json_sub.try_recv() {
        sample = s;
    }
    assert_eq!(sample.encoding().to_string(), "application/json");
    let v: Value = serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
    assert_eq!(v["law"], "slotine_li", "{v}");
    for name in ["m1", "m2"] {
        assert!(v["estimate"][name].is_number(), "no estimate named {name}: {v}");
        assert!(v["true"][name].is_number(), "no true value named {name}: {v}");
    }
}
