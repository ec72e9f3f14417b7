//! The plant side of the contract's limits and command flags, across processes: a plant announces
//! its torque limit in PlantInfo and never applies more (it saturates and flags
//! TORQUE_SATURATED), and a controller that ends with a FINAL command gets the brakes and an INFO
//! line, not a watchdog WARN. The test process plays the controller.

mod common;
use common::*;
use msgs::{command_flags, names, pack, state_flags, JointState, PlantInfo, TorqueCommand};
use std::process::Child;
use std::time::Duration;
use transport::clock::now_ns;
use transport::ipc::{Endpoint, Pub, Sub};

/// The test's controller side on `inst`.
struct Ctl {
    _ep: Endpoint,
    cmd: Pub<TorqueCommand>,
    state: Sub<JointState>,
    info: Sub<PlantInfo>,
    seq: u64,
}

impl Ctl {
    fn open(inst: &str) -> Self {
        let ep = Endpoint::new(inst, "controller").unwrap();
        Self {
            cmd: ep.publisher(names::TORQUE_COMMAND).unwrap(),
            state: ep.subscriber(names::JOINT_STATE).unwrap(),
            info: ep.subscriber(names::PLANT_INFO).unwrap(),
            _ep: ep,
            seq: 0,
        }
    }

    /// The plant's announcement (within 10 s).
    fn plant_info(&self) -> PlantInfo {
        let end = now_ns() + 10_000_000_000;
        while now_ns() < end {
            if let Some(p) = self.info.latest().unwrap() {
                return p;
            }
            self.info.wait(Duration::from_millis(20)).unwrap();
        }
        panic!("no PlantInfo within 10 s");
    }

    /// For `dur_ns`, answer each newest state with `tau` and `flags` (none when `tau` is None);
    /// returns every state received.
    fn answer(&mut self, dur_ns: u64, tau: Option<&[f64]>, flags: u32) -> Vec<JointState> {
        let end = now_ns() + dur_ns;
        let mut got = Vec::new();
        while now_ns() < end {
            self.state.wait(Duration::from_millis(5)).unwrap();
            let mut newest = None;
            self.state
                .drain(|s| {
                    got.push(*s);
                    newest = Some(*s);
                })
                .unwrap();
            if let (Some(s), Some(tau)) = (newest, tau) {
                self.cmd
                    .send_and_notify(TorqueCommand {
                        seq: self.seq,
                        stamp_ns: now_ns(),
                        state_seq: s.seq,
                        state_stamp_ns: s.stamp_ns,
                        dof: s.dof,
                        flags,
                        tau: pack(tau),
                    })
                    .unwrap();
                self.seq += 1;
            }
        }
        got
    }
}

/// A Lewis scenario whose plant saturates at `limit` N m per joint.
fn limited_scenario(tag: &str, limit: &str) -> std::path::PathBuf {
    let base = std::fs::read_to_string(scenario("lewis_pd.toml")).unwrap();
    assert!(base.contains("torque_limit = 1000.0"));
    let f = out_dir(tag).join("limited.toml");
    std::fs::write(
        &f,
        base.replace("torque_limit = 1000.0", &format!("torque_limit = {limit}")),
    )
    .unwrap();
    f
}

/// Commands far beyond the announced limit: every state after them carries a measured torque
/// within tau_max and the TORQUE_SATURATED flag. Returns the announced tau_max.
fn holds_to_its_limit(plant: &mut Child, ctl: &mut Ctl, dof: usize, asked: f64) -> Vec<f64> {
    let info = ctl.plant_info();
    assert_eq!(info.validate(), Ok(()), "{info:?}");
    let tau_max = info.tau_max[..dof].to_vec();
    let cmd = vec![asked; dof];
    let states = ctl.answer(400_000_000, Some(&cmd), 0);
    let log = term(plant);
    // The first states predate the commands; from the first one flagged saturated on, the plant
    // must apply the limit, never more.
    let first = states
        .iter()
        .position(|s| s.flags & state_flags::TORQUE_SATURATED != 0)
        .unwrap_or_else(|| panic!("no state flagged TORQUE_SATURATED of {}\n{log}", states.len()));
    let after = &states[first..];
    assert!(after.len() > 100, "{} states after saturation\n{log}", after.len());
    for s in after {
        assert!(s.flags & state_flags::HAS_MEASURED_TORQUE != 0);
        for (j, (tau, lim)) in s.tau_measured.iter().zip(&tau_max).enumerate() {
            assert!(
                tau.abs() <= *lim,
                "state {}: joint {} applied {tau} N m, announced tau_max {lim}\n{log}",
                s.seq,
                j + 1,
            );
        }
    }
    // While the commands flow, the applied torque is the limit itself (clipped, not dropped).
    let at_limit = after
        .iter()
        .filter(|s| s.flags & state_flags::COMMAND_TIMEOUT == 0)
        .filter(|s| (0..dof).all(|j| s.tau_measured[j] == tau_max[j]))
        .count();
    assert!(
        at_limit * 2 >= after.len(),
        "{at_limit} of {} states at the limit\n{log}",
        after.len()
    );
    tau_max
}

#[test]
fn plant_sim_node_announces_and_enforces_its_torque_limit() {
    let inst = instance("lim-sim");
    let cfg = limited_scenario("lim-sim", "[5.0, 3.0]");
    let mut plant = spawn(
        PLANT,
        &[
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--duration",
            "30",
        ],
    );
    let mut ctl = Ctl::open(&inst);
    let tau_max = holds_to_its_limit(&mut plant, &mut ctl, 2, 50.0);
    assert_eq!(tau_max, [5.0, 3.0]);
    drop(ctl);
    assert_no_leftovers(&inst);
}

#[test]
fn the_bridge_skeleton_announces_and_enforces_its_hardware_limit() {
    let inst = instance("lim-skel");
    let mut bridge = spawn(SKELETON, &["--instance", &inst, "--duration", "30"]);
    let mut ctl = Ctl::open(&inst);
    let tau_max = holds_to_its_limit(&mut bridge, &mut ctl, 1, 1000.0);
    assert_eq!(tau_max, [100.0]);
    drop(ctl);
    assert_no_leftovers(&inst);
}

/// Commands for 300 ms, the last one flagged `last_flags`, then none for 300 ms; the plant's log
/// and the states. The plant's watchdog time is 50 ms, so a loaded test machine does not make
/// the test's own controller look dead before its last command.
fn stop_commanding(tag: &str, last_flags: u32) -> (String, Vec<JointState>) {
    let inst = instance(tag);
    let base = std::fs::read_to_string(scenario("lewis_pd.toml")).unwrap();
    assert!(base.contains("command_timeout_ms = 5 "));
    let cfg = out_dir(tag).join("slow_watchdog.toml");
    std::fs::write(
        &cfg,
        base.replace("command_timeout_ms = 5 ", "command_timeout_ms = 50 "),
    )
    .unwrap();
    let mut plant = spawn(
        PLANT,
        &[
            "--config",
            cfg.to_str().unwrap(),
            "--instance",
            &inst,
            "--duration",
            "30",
        ],
    );
    let mut ctl = Ctl::open(&inst);
    ctl.plant_info();
    let mut states = ctl.answer(300_000_000, Some(&[1.0, 1.0]), command_flags::SAFE);
    // One last command, answering the newest state, then silence.
    let s = *states.last().expect("states flow");
    ctl.cmd
        .send_and_notify(TorqueCommand {
            seq: ctl.seq,
            stamp_ns: now_ns(),
            state_seq: s.seq,
            state_stamp_ns: s.stamp_ns,
            dof: 2,
            flags: last_flags,
            tau: pack(&[1.0, 1.0]),
        })
        .unwrap();
    states.extend(ctl.answer(400_000_000, None, 0));
    let log = term(&mut plant);
    drop(ctl);
    assert_no_leftovers(&inst);
    (log, states)
}

#[test]
fn a_final_command_ends_with_the_brakes_on_and_no_warning() {
    let (log, states) = stop_commanding("final-end", command_flags::FINAL | command_flags::SAFE);
    assert!(log.contains("controller ended its run: brakes on"), "{log}");
    assert!(!log.contains("watchdog engaged at"), "{log}");
    assert!(log.contains("watchdog engaged 0 times"), "{log}");
    assert!(
        !log.lines().any(|l| l.contains("WARN")),
        "a WARN at a normal end:\n{log}"
    );
    // Braked: the arm stands still, and every state says no command drives it.
    let last = states.last().unwrap();
    assert!(last.flags & state_flags::COMMAND_TIMEOUT != 0);
    let n = states.len();
    assert!(
        states[n - 20..]
            .iter()
            .all(|s| s.q == last.q && s.qd[..2] == [0.0, 0.0]),
        "{log}"
    );
    // The same end without FINAL is a dead controller: the watchdog engages and warns.
    let (log, _) = stop_commanding("final-none", command_flags::SAFE);
    assert!(
        log.lines()
            .any(|l| l.contains("WARN") && l.contains("watchdog engaged")),
        "{log}"
    );
    assert!(!log.contains("controller ended its run"), "{log}");
}
