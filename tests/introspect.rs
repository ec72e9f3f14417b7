//! `armctl list` / `armctl status`, the monitor's names and timeout, and the compare figures
//! (truth over time, event marks, PNG), against the real binaries. Each test has its own
//! instance and its own registry directory (ARMCTL_RUNTIME_DIR).

mod common;

use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn runtime_dir(tag: &str) -> PathBuf {
    out_dir(&format!("{tag}-runtime"))
}

fn armctl(rt: &Path, args: &[&str]) -> Output {
    Command::new(ARMCTL)
        .args(args)
        .env("ARMCTL_RUNTIME_DIR", rt)
        .output()
        .unwrap()
}

fn json(o: &Output) -> Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("not JSON ({e})\n{}", text(o)))
}

fn strs(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn list_and_status_of_a_running_realtime_run_show_its_law_arm_and_names() {
    let tag = "intro-live";
    let (inst, rt, out) = (instance(tag), runtime_dir(tag), out_dir(tag));
    let run = Command::new(ARMCTL)
        .args(["run", scenario("lewis_slotine_li.toml").to_str().unwrap()])
        .args(["--instance", &inst, "--out", out.to_str().unwrap(), "--duration", "6"])
        .env("ARMCTL_RUNTIME_DIR", &rt)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    // The first status that answers with the controller's own numbers.
    let status = poll(30.0, || {
        let o = armctl(&rt, &["status", "--instance", &inst, "--json"]);
        o.status.success().then(|| json(&o))
    })
    .expect("armctl status never answered for the running instance");
    let reg = &status["registry"];
    assert_eq!(status["state"], "running", "{status:#}");
    assert_eq!(
        (reg["law"].as_str(), reg["arm"].as_str()),
        (Some("slotine_li"), Some("lewis")),
        "{status:#}"
    );
    assert_eq!(
        (reg["mode"].as_str(), reg["rate_hz"].as_f64()),
        (Some("realtime"), Some(1000.0))
    );
    assert_eq!(reg["alive"], true);
    assert_eq!(strs(&reg["joint_names"]), ["q1", "q2"]);
    assert_eq!(strs(&reg["param_names"]), ["m1", "m2"]);
    let st = &status["status"];
    assert_eq!(st["law"], "slotine_li");
    assert_eq!(strs(&st["error_names"]), ["q1", "q2"]);
    let est = st["estimates"].as_array().unwrap();
    let named: Vec<(String, f64)> = est
        .iter()
        .map(|e| (e["name"].as_str().unwrap().to_string(), e["truth"].as_f64().unwrap()))
        .collect();
    assert_eq!(named, [("m1".to_string(), 0.8), ("m2".to_string(), 2.3)]);
    assert!(status["loop_timing"]["ticks"].as_u64().unwrap() > 0, "{status:#}");
    assert_eq!(status["plant_info"]["model"], "lewis");
    let roles: Vec<String> = status["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|n| n["alive"] == true)
        .map(|n| n["role"].as_str().unwrap().to_string())
        .collect();
    assert!(
        roles.contains(&"controller".into()) && roles.contains(&"plant".into()),
        "{roles:?}"
    );

    // The human status names the estimates with their truth.
    let o = armctl(&rt, &["status", "--instance", &inst]);
    let human = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        human.contains("slotine_li on lewis (2 DOF), realtime at 1000 Hz"),
        "{human}"
    );
    assert!(
        human.contains("m1: ") && human.contains("(0.8000)") && human.contains("(2.3000)"),
        "{human}"
    );

    // list: the same instance, running, with its nodes; the table says the same.
    let o = armctl(&rt, &["list", "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let all = json(&o);
    let mine = all
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["instance"] == inst.as_str())
        .unwrap_or_else(|| panic!("{inst} not listed: {all:#}"));
    assert_eq!(mine["state"], "running");
    assert_eq!(mine["registry"]["law"], "slotine_li");
    assert!(mine["status"]["t"].as_f64().is_some(), "{mine:#}");
    let o = armctl(&rt, &["list"]);
    let table = String::from_utf8_lossy(&o.stdout);
    let line = table
        .lines()
        .find(|l| l.starts_with(&inst))
        .unwrap_or_else(|| panic!("{table}"));
    for want in [
        "running",
        "slotine_li",
        "lewis",
        "1000",
        "realtime",
        "controller",
        "plant",
    ] {
        assert!(line.contains(want), "{want:?} not in {line:?}");
    }

    let o = run.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    // The monitor that `armctl run` started named the estimates from the registry.
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("theta^=[m1="), "{stdout}");
    // The controller withdrew its description at its end: nothing is left to list.
    assert!(!rt.join(format!("{inst}.json")).exists());
    let o = armctl(&rt, &["list", "--json"]);
    assert!(!json(&o)
        .as_array()
        .unwrap()
        .iter()
        .any(|s| s["instance"] == inst.as_str()));
    assert_no_leftovers(&inst);
}

#[test]
fn status_of_a_missing_instance_exits_1_and_of_a_bad_name_2() {
    let tag = "intro-missing";
    let (inst, rt) = (instance(tag), runtime_dir(tag));
    let o = armctl(&rt, &["status", "--instance", &inst, "--timeout", "0.5"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("armctl status: instance {inst} not found")),
        "{}",
        text(&o)
    );
    let o = armctl(&rt, &["status", "--instance", "no/slash"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    // Looking did not create the instance.
    assert_no_leftovers(&inst);
}

#[test]
fn a_killed_controller_leaves_its_description_which_list_shows_as_dead() {
    let tag = "intro-killed";
    let (inst, rt) = (instance(tag), runtime_dir(tag));
    let cfg = scenario("lewis_slotine_li.toml");
    // A controller alone waits for its plant: long enough to be killed while described.
    let mut ctl = Command::new(CONTROLLER)
        .args(["--config", cfg.to_str().unwrap(), "--instance", &inst, "--lockstep"])
        .env("ARMCTL_RUNTIME_DIR", &rt)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let entry = rt.join(format!("{inst}.json"));
    assert!(
        poll(20.0, || entry.exists().then_some(())).is_some(),
        "the controller never described itself"
    );
    let o = armctl(&rt, &["list", "--json"]);
    let live = json(&o);
    let live = live
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["instance"] == inst.as_str())
        .cloned();
    assert_eq!(
        live.as_ref().map(|s| s["state"].clone()),
        Some("running".into()),
        "{live:?}"
    );
    kill9(&mut ctl);
    let o = armctl(&rt, &["list", "--json"]);
    let all = json(&o);
    let dead = all
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["instance"] == inst.as_str())
        .unwrap_or_else(|| panic!("{all:#}"));
    assert_eq!(dead["state"], "dead", "{dead:#}");
    assert_eq!(dead["registry"]["alive"], false);
    let o = armctl(&rt, &["list"]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.contains(&format!("registry entry of dead pid {}", ctl.id())),
        "{table}"
    );
    // Clean up what the kill left in shared memory.
    let ep = transport::ipc::Endpoint::new(&inst, "cleanup").unwrap();
    ep.cleanup_dead_nodes();
    drop(ep);
    assert_no_leftovers(&inst);
}

#[test]
fn the_monitor_says_its_instance_is_empty_and_gives_up_after_its_timeout() {
    let inst = instance("intro-monitor");
    let t0 = Instant::now();
    let o = Command::new(MONITOR)
        .args(["--instance", &inst, "--timeout", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains(&format!(
            "instance {inst} is empty (no controller or plant node); waiting up to 1 s"
        )),
        "{}",
        text(&o)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("monitor: no controller on instance {inst} within 1 s")),
        "{}",
        text(&o)
    );
    // It did give up (not a timing assertion: a generous bound on "it ended by itself").
    assert!(t0.elapsed() < Duration::from_secs(60));
    assert_no_leftovers(&inst);
}

/// The points of the polyline drawn for the legend entry `label`.
fn polyline_of(svg: &str, label: &str) -> Vec<(f64, f64)> {
    let at = svg
        .find(&format!(">{label}</text>"))
        .unwrap_or_else(|| panic!("no {label:?} in the figure"));
    let start = svg[..at].rfind("<polyline").unwrap();
    let pts = svg[start..]
        .split("points=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap();
    pts.split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

#[test]
fn compare_draws_the_truth_step_and_event_marks_and_writes_png() {
    let out = out_dir("intro-compare");
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/experiments/payload_change/payload_slotine_li.toml");
    let o = Command::new(ARMCTL)
        .args(["compare", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--duration", "7", "--png", "--jobs", "1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    let est = read("estimates.svg");
    // m2 is +50 % from t = 5 s (the scenario's parameter change): its truth, normalised by the
    // initial truth, is a step from 1 to 1.5 at the change; m1 does not move.
    let step = polyline_of(&est, "m2 true");
    let mut ys: Vec<f64> = step.iter().map(|p| p.1).collect();
    ys.dedup();
    assert_eq!(ys.len(), 2, "a step has two levels: {step:?}");
    let x_step = step.iter().find(|p| p.1 == ys[1]).unwrap().0;
    let flat = polyline_of(&est, "others true");
    assert_eq!(flat[0].1, ys[0], "m2's truth starts at 1 like the others");
    // The levels sit on the y axis' ticks 1 and 1.5 (a tick label is drawn 4 px below its line).
    let tick_y = |label: &str| -> f64 {
        let at = est.find(&format!(r#"text-anchor="end">{label}</text>"#)).unwrap();
        let start = est[..at].rfind("<text").unwrap();
        let y: f64 = est[start..]
            .split("y=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        y - 4.0
    };
    assert!(
        (ys[0] - tick_y("1")).abs() < 0.11,
        "{ys:?} vs tick 1 at {}",
        tick_y("1")
    );
    assert!(
        (ys[1] - tick_y("1.5")).abs() < 0.11,
        "{ys:?} vs tick 1.5 at {}",
        tick_y("1.5")
    );
    assert!(!est.contains(">m1 true</text>"), "m1's truth does not change");
    // The change is marked on every time axis, at the step.
    for f in ["estimates.svg", "tracking_error.svg", "torque.svg"] {
        let svg = read(f);
        let marks: Vec<&str> = svg
            .match_indices(r#"<line class="mark parameter-change" x1=""#)
            .map(|(i, _)| &svg[i..])
            .collect();
        assert!(!marks.is_empty(), "no parameter-change mark in {f}");
        for m in marks {
            let x: f64 = m
                .split("x1=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            assert!((x - x_step).abs() < 0.11, "{f}: mark at x={x}, truth steps at {x_step}");
        }
        assert!(svg.contains("true parameters change"), "{f}: no legend for the mark");
        // And the PNG beside it: the magic, then IHDR's width and height (2 px per SVG unit).
        let png = std::fs::read(out.join(f).with_extension("png")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{f}");
        assert_eq!(&png[12..16], b"IHDR");
        let be = |b: &[u8]| u32::from_be_bytes(b.try_into().unwrap());
        let (w, h) = (be(&png[16..20]), be(&png[20..24]));
        let svg_h: f64 = svg
            .split("height=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!((w, h), (1800, (svg_h * 2.0).ceil() as u32), "{f}");
        assert!(png.len() > 10_000, "{f}: {} bytes, an empty image?", png.len());
    }
}
