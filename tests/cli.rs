//! Bad input is rejected before anything starts, with the file, line, key and reason, exit 2;
//! every executable has the same exit codes, `--version`, and tagged log lines without colour
//! when not on a terminal.

mod common;
use common::*;
use std::process::Command;

fn write(tag: &str, text: &str) -> std::path::PathBuf {
    let p = out_dir(tag).join("bad.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn bad_scenario(tag: &str, from: &str, to: &str) -> std::path::PathBuf {
    let good = std::fs::read_to_string(scenario("lewis_slotine_li.toml")).unwrap();
    assert!(good.contains(from), "fixture changed: {from}");
    write(tag, &good.replacen(from, to, 1))
}

#[test]
fn every_binary_rejects_a_bad_scenario_with_its_location() {
    let p = bad_scenario("cli-kd", "kd = 20.0", "kd = -20.0");
    let line = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("kd = -20.0"))
        .unwrap()
        + 1;
    let inst = instance("cli");
    for (bin, args) in [
        (ARMCTL, vec!["run", p.to_str().unwrap(), "--instance", &inst]),
        (CONTROLLER, vec!["--config", p.to_str().unwrap(), "--instance", &inst]),
    ] {
        let o = Command::new(bin).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{bin}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(&format!("bad.toml:{line}:")), "{bin}: {err}");
        assert!(err.contains("controller.kd") && err.contains("-20"), "{bin}: {err}");
    }
    // The plant reads only the plant's part of a scenario (tests/plant_description.rs): a bad
    // plant key is its bad input.
    let p = bad_scenario("cli-substeps", "substeps = 4", "substeps = 0");
    let o = Command::new(PLANT)
        .args(["--config", p.to_str().unwrap(), "--instance", &inst])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml:") && err.contains("plant.substeps"), "{err}");
    assert_no_leftovers(&inst);
}

#[test]
fn unknown_key_is_rejected_with_file_and_line() {
    let p = bad_scenario("cli-key", "lambda = 5.0", "lambda = 5.0\nlamda = 5.0");
    let o = Command::new(ARMCTL)
        .args(["check", p.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml:") && err.contains("lamda"), "{err}");
}

const UDP_BRIDGE: &str = env!("CARGO_BIN_EXE_udp-bridge");
const UDP_DEVICE: &str = env!("CARGO_BIN_EXE_udp-sim-device");

/// An executable: binary, prefix arguments (`armctl <name>`), the other arguments it needs, and
/// whether it takes `--instance` and `--config`.
type Exe = (&'static str, Vec<&'static str>, Vec<&'static str>, bool, bool);

/// Every executable, by its own name and as `armctl <name>`.
fn executables() -> Vec<Exe> {
    let udp = vec!["--device", "127.0.0.1:9", "--listen", "127.0.0.1:0"];
    vec![
        (CONTROLLER, vec![], vec![], true, true),
        (ARMCTL, vec!["controller-node"], vec![], true, true),
        (PLANT, vec![], vec![], true, true),
        (ARMCTL, vec!["plant-sim-node"], vec![], true, true),
        (MONITOR, vec![], vec![], true, false),
        (ARMCTL, vec!["monitor"], vec![], true, false),
        (SKELETON, vec![], vec![], true, false),
        (ARMCTL, vec!["bridge-skeleton"], vec![], true, false),
        (UDP_BRIDGE, vec![], udp.clone(), true, true),
        (ARMCTL, vec!["udp-bridge"], udp, true, true),
        (
            UDP_DEVICE,
            vec![],
            vec!["--listen", "127.0.0.1:0", "--bridge", "127.0.0.1:9"],
            false,
            true,
        ),
        (ARMCTL, vec!["conformance"], vec![], true, false),
    ]
}

/// One exit-code table (README, "Exit codes"): 0 ok, 1 runtime fault, 2 bad input, whichever
/// executable gets the bad --instance, the missing scenario or the unknown flag.
#[test]
fn every_executable_exits_2_on_bad_input() {
    let missing = "/nonexistent/scenario.toml";
    let good = scenario("lewis_slotine_li.toml").to_str().unwrap().to_string();
    let inst = instance("cli-codes");
    let run = |bin: &str, args: &[String]| Command::new(bin).args(args).output().unwrap();
    for (bin, prefix, rest, takes_instance, takes_config) in executables() {
        let what = format!("{bin} {prefix:?}");
        let with = |config: Option<&str>, instance: Option<&str>, extra: &[&str]| -> Vec<String> {
            let mut v: Vec<String> = prefix.iter().chain(&rest).map(|s| s.to_string()).collect();
            if let (true, Some(c)) = (takes_config, config) {
                v.extend(["--config".to_string(), c.to_string()]);
            }
            if let (true, Some(i)) = (takes_instance, instance) {
                v.extend(["--instance".to_string(), i.to_string()]);
            }
            v.extend(extra.iter().map(|s| s.to_string()));
            v
        };
        if takes_instance {
            let o = run(bin, &with(Some(&good), Some("a/b"), &[]));
            assert_eq!(o.status.code(), Some(2), "{what} --instance a/b: {}", text(&o));
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(err.contains("invalid instance name"), "{what}: {}", text(&o));
        }
        if takes_config {
            let o = run(bin, &with(Some(missing), Some(&inst), &[]));
            assert_eq!(o.status.code(), Some(2), "{what} --config {missing}: {}", text(&o));
            assert!(
                String::from_utf8_lossy(&o.stderr).contains(missing),
                "{what}: {}",
                text(&o)
            );
        }
        let o = run(bin, &with(Some(&good), Some(&inst), &["--no-such-flag"]));
        assert_eq!(o.status.code(), Some(2), "{what} --no-such-flag: {}", text(&o));
    }
    // armctl's own subcommands.
    let good = good.as_str();
    for args in [
        vec!["run", good, "--instance", "a/b"],
        vec!["run", missing],
        vec!["check", missing],
        vec!["check"],
        vec!["compare", missing],
        vec!["soak", "--scenario", missing],
        vec!["bench", "loop", "--scenario", missing],
        vec!["report", "/nonexistent/run-dir"],
        vec!["no-such-command"],
    ] {
        let o = Command::new(ARMCTL).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "armctl {args:?}: {}", text(&o));
    }
    assert_no_leftovers(&inst);
}

#[test]
fn every_executable_has_version() {
    let mut names = vec![];
    for (bin, prefix, _, _, _) in executables() {
        let o = Command::new(bin).args(&prefix).arg("--version").output().unwrap();
        assert!(o.status.success(), "{bin} {prefix:?}: {}", text(&o));
        let out = String::from_utf8_lossy(&o.stdout).trim().to_string();
        let (name, version) = out.split_once(' ').unwrap_or_else(|| panic!("{bin}: {out:?}"));
        assert_eq!(version, env!("CARGO_PKG_VERSION"), "{bin} {prefix:?}");
        names.push(name.to_string());
    }
    let o = Command::new(ARMCTL).arg("--version").output().unwrap();
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).trim(),
        format!("armctl {}", env!("CARGO_PKG_VERSION"))
    );
    assert!(
        names.contains(&"controller-node".to_string()) && names.contains(&"udp-sim-device".to_string()),
        "{names:?}"
    );
}

/// A run with its stderr in a pipe (as in compare's run.log): every line carries the process it
/// comes from, and none has a colour code.
#[test]
fn log_lines_are_tagged_and_plain_when_not_a_terminal() {
    let out = out_dir("cli-logs");
    let inst = instance("cli-logs");
    let o = Command::new(ARMCTL)
        .args([
            "run",
            scenario("lewis_slotine_li.toml").to_str().unwrap(),
            "--lockstep",
            "--duration",
            "0.2",
        ])
        .args(["--no-monitor", "--instance", &inst, "--out", out.to_str().unwrap()])
        .env_remove("NO_COLOR")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains('\x1b'), "colour codes in a pipe: {err}");
    let tags = ["controller-node", "plant-sim-node", "monitor", "armctl"];
    let mut seen = std::collections::BTreeSet::new();
    for line in err.lines().filter(|l| !l.trim().is_empty()) {
        // `<time> <LEVEL> <tag>: ...` (tracing) or `<tag>: ...` (a plain error line).
        let words: Vec<&str> = line.split_whitespace().collect();
        let tag = tags
            .iter()
            .find(|t| words.get(2).is_some_and(|w| *w == format!("{t}:")) || line.starts_with(&format!("{t}: ")));
        let tag = tag.unwrap_or_else(|| panic!("untagged log line: {line:?}\n{err}"));
        seen.insert(*tag);
    }
    assert!(
        seen.contains("controller-node") && seen.contains("plant-sim-node"),
        "{seen:?}\n{err}"
    );
    assert_no_leftovers(&inst);
}

/// compare's run.log files (each run's nodes write their stderr there): plain and tagged.
#[test]
fn compare_run_logs_have_no_colour() {
    let out = out_dir("cli-compare-log");
    let o = Command::new(ARMCTL)
        .args([
            "compare",
            scenario("lewis_pd.toml").to_str().unwrap(),
            "--duration",
            "0.1",
            "--jobs",
            "1",
            // The nodes' logs exist where the nodes run as processes.
            "--cross-process",
        ])
        .args(["--out", out.to_str().unwrap()])
        .env_remove("NO_COLOR")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let logs: Vec<_> = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .map(|d| d.unwrap().path().join("run.log"))
        .collect();
    assert_eq!(logs.len(), 1, "{logs:?}");
    let log = std::fs::read_to_string(&logs[0]).unwrap();
    assert!(
        log.contains(" INFO controller-node: ") && log.contains(" INFO plant-sim-node: "),
        "{log}"
    );
    assert!(!log.contains('\x1b'), "colour codes in {}: {log}", logs[0].display());
}

#[test]
fn type_errors_name_the_key_and_bad_names_are_refused() {
    // An inline table where a number is expected, and a law given as an array.
    for (from, to, key, reason) in [
        (
            "kd = 20.0",
            "kd = { value = 20.0 }",
            "controller.kd",
            "invalid type: map, expected a number",
        ),
        (
            "law = \"slotine_li\"",
            "law = [\"slotine_li\"]",
            "controller.law",
            "invalid type: sequence, expected a string",
        ),
        (
            "lambda = 5.0",
            "lambda = 5.0\nlambda = 6.0",
            "controller.lambda",
            "duplicate key",
        ),
    ] {
        let p = bad_scenario("cli-types", from, to);
        let line = std::fs::read_to_string(&p)
            .unwrap()
            .lines()
            .collect::<Vec<_>>()
            .iter()
            .rposition(|l| l.starts_with(key.rsplit('.').next().unwrap()))
            .unwrap()
            + 1;
        let o = Command::new(ARMCTL)
            .args(["check", p.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        let want = format!("bad.toml:{line}:");
        assert!(
            err.contains(&want) && err.contains(&format!(": {key}: {reason}")),
            "want {want} {key}: {reason}\n{err}"
        );
    }
    // A name that would put the run directory outside out/: refused, nothing created.
    let p = bad_scenario("cli-name", "name = \"lewis_slotine_li\"", "name = \"../../ESCAPED\"");
    let cwd = out_dir("cli-name-cwd").join("a").join("b");
    std::fs::create_dir_all(&cwd).unwrap();
    let o = Command::new(ARMCTL)
        .current_dir(&cwd)
        .args([
            "run",
            p.to_str().unwrap(),
            "--lockstep",
            "--duration",
            "0.1",
            "--no-monitor",
            "--instance",
            &instance("cli-name"),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains(": name: "), "{}", text(&o));
    let escaped = cwd.join("out/../../ESCAPED-lockstep");
    assert!(
        !escaped.exists() && !cwd.join("../ESCAPED-lockstep").exists(),
        "{}",
        escaped.display()
    );
    // Invalid UTF-8: the line and column of the first bad byte.
    let good = std::fs::read(scenario("lewis_slotine_li.toml")).unwrap();
    let at = good.windows(4).position(|w| w == b"kd =").unwrap();
    let mut bad = good.clone();
    bad[at + 1] = 0xff;
    let p = out_dir("cli-utf8").join("bad.toml");
    std::fs::write(&p, &bad).unwrap();
    let line = good[..at].iter().filter(|b| **b == b'\n').count() + 1;
    let o = Command::new(ARMCTL)
        .args(["check", p.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("bad.toml:{line}:2: ")) && err.contains("invalid UTF-8"),
        "{err}"
    );
}

#[test]
fn missing_file_and_bad_instance_are_clear_errors() {
    let o = Command::new(ARMCTL)
        .args(["run", "/nonexistent/scenario.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/scenario.toml"));
    let o = Command::new(MONITOR).args(["--instance", "a/b"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("invalid instance name"));
}

#[test]
fn shipped_scenarios_validate() {
    let files: Vec<_> = [
        "lewis_slotine_li.toml",
        "lewis_pd.toml",
        "lewis_computed_torque.toml",
        "pendulum_slotine_li.toml",
    ]
    .iter()
    .map(|f| scenario(f))
    .collect();
    let o = Command::new(ARMCTL).arg("check").args(&files).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

/// `armctl run --plant udp|skeleton`: the same controller against a bridge chain, end to end,
/// with the summary and a clean instance (loose checks: real time on a shared machine).
#[test]
fn run_drives_the_udp_chain_and_the_skeleton_in_place_of_the_simulator() {
    for (plant, scenario_file) in [
        ("udp", "lewis_slotine_li.toml"),
        ("skeleton", "pendulum_slotine_li.toml"),
    ] {
        let tag = format!("run-plant-{plant}");
        let (_, s, o) = armctl_run(
            &tag,
            scenario_file,
            &["--plant", plant, "--duration", "2", "--no-monitor"],
        );
        assert_eq!(s.mode, "realtime");
        assert_eq!(s.ended_by, "duration", "{plant}");
        assert!(s.ticks > 1000, "{plant}: {}", s.ticks);
        assert_eq!(s.rejected_states, 0, "{plant}");
        assert_plant_timing_reached(&s);
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("shared memory: clean"),
            "{plant}"
        );
    }
}

#[test]
fn run_refuses_a_bridge_chain_in_lockstep_and_the_skeleton_on_another_arm() {
    for (args, want) in [
        (
            vec!["--plant", "udp", "--lockstep"],
            "--plant udp runs in real time only",
        ),
        (vec!["--plant", "skeleton"], "--plant skeleton is a 1 kHz link1 arm"),
    ] {
        let o = Command::new(ARMCTL)
            .args([
                "run",
                scenario("lewis_slotine_li.toml").to_str().unwrap(),
                "--instance",
                &instance("refuse"),
            ])
            .args(&args)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn check_refuses_a_scenario_that_never_ends_at_16_mib() {
    // A symlink to /dev/zero once grew `armctl check` to 15 GB. Under a 1 GiB address-space
    // limit, so that without the cap this test fails (allocation failure) instead of eating
    // the machine's memory.
    let dir = out_dir("cli-dev-zero");
    let link = dir.join("zero.toml");
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    let mut cmd = Command::new(ARMCTL);
    cmd.args(["check", link.to_str().unwrap()]);
    // SAFETY: setrlimit is async-signal-safe; the closure touches no memory of the parent.
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: 1 << 30,
                rlim_max: 1 << 30,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let o = cmd.output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(
        String::from_utf8_lossy(&o.stderr).trim(),
        format!("{}: larger than 16 MiB", link.display())
    );
}

#[test]
fn report_of_a_corrupt_summary_is_bad_input() {
    let dir = out_dir("cli-report-corrupt");
    for (what, content) in [
        ("not JSON", "{bad".to_string()),
        ("cut mid-file", "{\"scenario\": \"lewis\", \"ticks\": 12".to_string()),
        ("empty", String::new()),
    ] {
        std::fs::write(dir.join("summary.json"), content).unwrap();
        let o = Command::new(ARMCTL)
            .args(["report", dir.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{what}: {}", text(&o));
        // Named as file:line:col, as every bad input.
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("summary.json:1:") && err.contains(": not valid JSON: "),
            "{what}: {}",
            text(&o)
        );
    }
}
