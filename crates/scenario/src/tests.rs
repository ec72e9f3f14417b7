use super::*;

const GOOD: &str = r#"
name = "t"
[run]
rate_hz = 1000
duration_s = 2
[arm]
model = "lewis"
[plant]
theta = { m1 = 0.8, m2 = 2.3 }
[controller]
law = "slotine_li"
theta = { m1 = 0.0, m2 = 0.0 }
kd = 20
lambda = [5, 5]
gamma = 10
[trajectory]
kind = "sinusoid"
amplitude = [1, 1]
omega_rad_s = [1, 1]
phase_rad = [0, 1.5707963267948966]
"#;

fn parse_str(text: &str) -> Result<Scenario, ConfigError> {
    parse(Path::new("test.toml"), text)
}

fn err_of(text: &str) -> ConfigError {
    parse_str(text).expect_err("scenario should be rejected")
}

#[test]
fn good_scenario_parses() {
    let s = parse_str(GOOD).unwrap();
    assert_eq!(s.arm.dof(), 2);
    assert_eq!(s.plant.theta, vec![0.8, 2.3]);
    assert_eq!(s.controller.get(crate::laws::GAMMA), &[10.0, 10.0]);
    assert_eq!(s.ticks(), 2000);
    assert_eq!(s.period_ns(), 1_000_000);
}

#[test]
fn unknown_key_names_line_and_key() {
    let e = err_of(&GOOD.replace("kd = 20", "kd = 20\nkv = 3"));
    assert_eq!(e.line, 14, "{e}");
    assert!(e.to_string().contains("kv"), "{e}");
    assert!(e.to_string().starts_with("test.toml:14:"), "{e}");
}

#[test]
fn semantic_errors_point_at_the_value() {
    let cases: &[(&str, &str, &str, usize)] = &[
        ("rate_hz = 1000", "rate_hz = 0", "run.rate_hz", 4),
        ("rate_hz = 1000", "rate_hz = 3e9", "run.rate_hz", 4),
        ("kd = 20", "kd = -1", "controller.kd", 13),
        ("lambda = [5, 5]", "lambda = [5, 5, 5]", "controller.lambda", 14),
        ("gamma = 10", "gamma = [1, 2, 3]", "controller.gamma", 15),
        ("model = \"lewis\"", "model = \"scara\"", "arm.model", 7),
        ("law = \"slotine_li\"", "law = \"magic\"", "controller.law", 11),
        (
            "theta = { m1 = 0.8, m2 = 2.3 }",
            "theta = { m1 = -0.8, m2 = 2.3 }",
            "plant.theta",
            9,
        ),
        (
            "theta = { m1 = 0.0, m2 = 0.0 }",
            "theta = { m1 = 0.0, m3 = 0.0 }",
            "controller.theta.m3",
            12,
        ),
        ("kind = \"sinusoid\"", "kind = \"zigzag\"", "trajectory.kind", 17),
    ];
    for (from, to, key, line) in cases {
        let e = err_of(&GOOD.replace(from, to));
        assert_eq!((e.key.as_str(), e.line), (*key, *line), "{from} -> {to}: {e}");
    }
}

#[test]
fn gains_not_used_by_the_law_are_rejected() {
    let pd = GOOD
        .replace("law = \"slotine_li\"", "law = \"pd_gravity\"")
        .replace("theta = { m1 = 0.0, m2 = 0.0 }", "theta_scale = 1.0");
    let e = err_of(&pd.replace("kd = 20", "kd = 20\nkp = 100"));
    assert_eq!(e.key, "controller.lambda", "{e}");
    assert!(e.reason.contains("not used by law pd_gravity"), "{e}");
}

#[test]
fn missing_gain_is_named() {
    let e = err_of(&GOOD.replace("gamma = 10\n", ""));
    assert_eq!(e.key, "controller.gamma");
    assert!(e.reason.contains("missing"), "{e}");
}

#[test]
fn theta_scale_scales_the_truth() {
    let s = parse_str(&GOOD.replace("theta = { m1 = 0.0, m2 = 0.0 }", "theta_scale = 1.3")).unwrap();
    assert!((s.controller.theta[1] - 2.99).abs() < 1e-12);
}

#[test]
fn bad_toml_syntax_is_located() {
    let e = err_of("[run\nrate_hz = 1");
    assert_eq!(e.line, 1, "{e}");
}

#[test]
fn shipped_scenarios_parse() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml")
            && !p.file_name().unwrap().to_string_lossy().starts_with("iceoryx2")
        {
            load(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 4, "expected the shipped scenarios in {dir:?}");
}

#[test]
fn fixed_laws_need_a_physical_model() {
    let pd = GOOD
        .replace("law = \"slotine_li\"", "law = \"computed_torque\"")
        .replace("lambda = [5, 5]\ngamma = 10", "kp = 100");
    let e = err_of(&pd);
    assert_eq!(e.key, "controller.theta", "{e}");
    assert!(e.reason.contains("not positive definite"), "{e}");
    parse_str(&pd.replace("theta = { m1 = 0.0, m2 = 0.0 }", "theta = { m1 = 1.0, m2 = 3.0 }")).unwrap();
}

fn with_traj(traj: &str) -> String {
    let i = GOOD.find("[trajectory]").unwrap();
    format!("{}[trajectory]\n{traj}\n", &GOOD[..i])
}

#[test]
fn csv_table_trajectory_is_read_and_bad_rows_are_located() {
    let dir = std::env::temp_dir().join(format!("scenario-table-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("t.csv"),
        "t,q1,q2,qd1,qd2,qdd1,qdd2\n0,0,0,0,0,0,0\n1,1,2,0,0,0,0\n",
    )
    .unwrap();
    let text = with_traj("kind = \"table\"\nfile = \"t.csv\"");
    let s = parse(&dir.join("s.toml"), &text).unwrap();
    let TrajectorySpec::Table { samples, .. } = &s.trajectory else {
        panic!("not a table")
    };
    assert_eq!(samples.len(), 2);
    assert_eq!(samples[1].1, vec![1.0, 2.0]);
    std::fs::write(dir.join("t.csv"), "0,0,0,0,0,0,0\n1,1,2,0,0\n").unwrap();
    let e = parse(&dir.join("s.toml"), &text).unwrap_err();
    assert_eq!(e.key, "trajectory.file");
    assert!(
        e.reason.contains("t.csv:2:") && e.reason.contains("expected 7 columns"),
        "{e}"
    );
    // A table past the cap (sparse: no disk used) is refused, not read.
    std::fs::File::create(dir.join("t.csv"))
        .unwrap()
        .set_len(crate::MAX_FILE_BYTES + 1)
        .unwrap();
    let e = parse(&dir.join("s.toml"), &text).unwrap_err();
    assert_eq!(e.key, "trajectory.file");
    assert!(e.reason.ends_with("t.csv: larger than 16 MiB"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn trajectory_kinds_take_only_their_keys() {
    parse_str(&with_traj(
        "kind = \"raised_cosine\"\namplitude = [0.5, 0.8]\nomega_rad_s = [6.28, 6.28]",
    ))
    .unwrap();
    parse_str(&with_traj(
        "kind = \"minimum_jerk\"\nq_from = [0, 0]\nq_to = [1, 1]\nmove_s = 2",
    ))
    .unwrap();
    parse_str(&with_traj(
        "kind = \"square_accel\"\namplitude = [1, 1]\nperiod_s = [2, 2]",
    ))
    .unwrap();
    let e = err_of(&with_traj(
        "kind = \"raised_cosine\"\namplitude = [0.5, 0.8]\nomega_rad_s = [1, 1]\nphase_rad = [0, 0]",
    ));
    assert_eq!(e.key, "trajectory.phase_rad", "{e}");
    let e = err_of(&with_traj("kind = \"minimum_jerk\"\nq_from = [0, 0]\nq_to = [1, 1]"));
    assert_eq!(e.key, "trajectory.move_s", "{e}");
    let e = err_of(&with_traj(
        "kind = \"square_accel\"\namplitude = [1, 1]\nperiod_s = [2, 0]",
    ));
    assert_eq!(e.key, "trajectory.period_s", "{e}");
}

#[test]
fn conditions_are_validated() {
    let s = parse_str(&format!(
        "{GOOD}\n[conditions]\nseed = 3\nnoise_q_std = 1e-4\ndisturbance = {{ kind = \"sinusoid\", amplitude = [1, 2], omega_rad_s = 3.0 }}\nparameter_change = {{ at_s = 5.0, theta = {{ m2 = 3.45 }} }}\n"
    ))
    .unwrap();
    assert_eq!(s.conditions.parameter_change, Some((5.0, vec![0.8, 3.45])));
    assert_eq!(
        s.conditions.disturbance,
        Some(DisturbanceSpec::Sinusoid {
            amplitude: vec![1.0, 2.0],
            omega: 3.0
        })
    );
    let e = err_of(&format!(
        "{GOOD}\n[conditions]\nparameter_change = {{ at_s = 5.0, theta = {{ m3 = 1.0 }} }}\n"
    ));
    assert_eq!(e.key, "conditions.parameter_change.theta.m3", "{e}");
    let e = err_of(&format!(
        "{GOOD}\n[conditions]\nparameter_change = {{ at_s = 5.0, theta = {{ m2 = -1.0 }} }}\n"
    ));
    assert!(e.reason.contains("not positive definite"), "{e}");
    let e = err_of(&format!("{GOOD}\n[conditions]\nnoise_qd_std = -1.0\n"));
    assert_eq!(e.key, "conditions.noise_qd_std", "{e}");
    let e = err_of(&format!(
        "{GOOD}\n[conditions]\ndisturbance = {{ kind = \"constant\", torque = [1, 2], std = [1, 1] }}\n"
    ));
    assert_eq!(e.key, "conditions.disturbance.std", "{e}");
}

#[test]
fn projection_bounds_are_checked() {
    let b = |s: &str| GOOD.replace("gamma = 10\n", &format!("gamma = 10\nbounds = {s}\n"));
    let s = parse_str(&b("{ m1 = [0.0, 2.0] }")).unwrap();
    assert_eq!(s.controller.bounds.as_ref().unwrap().0[0], 0.0);
    assert!(s.controller.bounds.as_ref().unwrap().1[1].is_infinite());
    let e = err_of(&b("{ m1 = [2.0, 1.0] }"));
    assert!(e.reason.contains("lower <= upper"), "{e}");
    let e = err_of(&b("{ m1 = [0.5, 2.0] }"));
    assert!(e.reason.contains("outside"), "{e}");
    let pd = GOOD
        .replace("law = \"slotine_li\"", "law = \"sliding_mode\"")
        .replace("gamma = 10\n", "alpha = 1.0\nphi = 0.1\ngamma = 10\n");
    let e = err_of(&pd);
    assert_eq!(e.key, "controller.gamma", "{e}");
    assert!(e.reason.contains("not used by law sliding_mode"), "{e}");
}

#[test]
fn pid_integral_gain_must_satisfy_the_stability_bound() {
    let pid = GOOD
        .replace("law = \"slotine_li\"", "law = \"computed_torque_pid\"")
        .replace("theta = { m1 = 0.0, m2 = 0.0 }", "theta_scale = 1.0")
        .replace("lambda = [5, 5]\ngamma = 10", "kp = 100\nki = 5000");
    let e = err_of(&pid);
    assert_eq!(e.key, "controller.ki", "{e}");
    assert!(e.reason.contains("K_p K_d"), "{e}");
    parse_str(&pid.replace("ki = 5000", "ki = 200")).unwrap();
}

#[test]
fn safety_and_watchdog_keys_are_validated() {
    let s = parse_str(&format!("{GOOD}\n[safety]\nstale_periods = 3\nsafe_action = \"zero\"\nresume = \"never\"\nq_min = [-3, -3]\nq_max = [3, 3]\ntau_max = 50\n")).unwrap();
    assert_eq!(
        (s.safety.stale_periods, s.safety.damping.clone(), s.safety.resume_after),
        (3, None, None)
    );
    assert_eq!(s.safety.tau_max, vec![50.0, 50.0]);
    let d = parse_str(GOOD).unwrap();
    assert_eq!(
        (d.safety.stale_periods, d.safety.resume_after, d.plant.command_timeout_s),
        (5, Some(10), 0.005)
    );
    let cases = [
        (
            "[safety]\nq_min = [1, 0]\nq_max = [0, 1]\n",
            "safety.q_min",
            "below q_max",
        ),
        ("[safety]\nsafe_action = \"brake\"\n", "safety.safe_action", "expected"),
        (
            "[safety]\nresume = \"never\"\nresume_after = 3\n",
            "safety.resume_after",
            "only used",
        ),
        (
            "[safety]\nsafe_action = \"zero\"\ndamping = 3\n",
            "safety.damping",
            "only used",
        ),
        ("[safety]\nstale_periods = 0\n", "safety.stale_periods", "1..=1000000"),
        ("[safety]\ntau_rate_max = -1\n", "safety.tau_rate_max", "> 0"),
    ];
    for (extra, key, why) in cases {
        let e = err_of(&format!("{GOOD}\n{extra}"));
        assert_eq!(e.key, key, "{extra}: {e}");
        assert!(e.reason.contains(why), "{extra}: {e}");
        assert!(e.line > 0, "{extra}: {e}");
    }
    let w = |x: &str| {
        GOOD.replace(
            "theta = { m1 = 0.8, m2 = 2.3 }",
            &format!("theta = {{ m1 = 0.8, m2 = 2.3 }}\n{x}"),
        )
    };
    assert_eq!(
        parse_str(&w("watchdog = \"hold\"")).unwrap().plant.watchdog,
        WatchdogAction::HoldLast
    );
    let e = err_of(&w("watchdog = \"coast\""));
    assert_eq!(e.key, "plant.watchdog", "{e}");
    let e = err_of(&w("watchdog_damping = 2.0"));
    assert_eq!(e.key, "plant.watchdog_damping", "{e}");
}

#[test]
fn a_name_must_be_a_plain_file_name_and_the_default_is_made_one() {
    for bad in ["../../ESCAPED", ".hidden", "a/b", "a b", "", &"n".repeat(65)] {
        let e = err_of(&GOOD.replace("name = \"t\"", &format!("name = {bad:?}")));
        assert_eq!((e.key.as_str(), e.line), ("name", 2), "{bad:?}: {e}");
    }
    let ok = parse_str(&GOOD.replace("name = \"t\"", "name = \"lewis_v1.2-b\"")).unwrap();
    assert_eq!(ok.name, "lewis_v1.2-b");
    let unnamed = GOOD.replace("name = \"t\"\n", "");
    let s = parse(Path::new("dir/..my run (2).toml"), &unnamed).unwrap();
    assert_eq!(s.name, "my_run__2_");
    assert!(name_defect(&s.name).is_none());
}

#[test]
fn every_law_reads_exactly_its_keys() {
    // The builder reads keys through the registry's constants; here, per shipped scenario (one at
    // least per law), the keys it read are the law's registry entry: none missing (a key the
    // user sets that does nothing), none extra (a key read that the parser never validated).
    let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let mut seen = std::collections::BTreeSet::new();
    for path in crate::files::shipped(&config).unwrap() {
        let s = crate::load(&path).unwrap();
        crate::laws::take_reads();
        drop(s.controller_law().unwrap());
        let mut read = crate::laws::take_reads();
        read.sort_unstable();
        read.dedup();
        let mut want: Vec<_> = crate::laws::keys(s.controller.law).0.iter().map(|k| k.name).collect();
        // Sliding mode reads the gains of its switching form only.
        let other = match s.controller.switching {
            crate::SwitchingForm::Parameter => crate::laws::K_SWITCH.name,
            crate::SwitchingForm::Joint => crate::laws::ALPHA.name,
        };
        if s.controller.law == arm_core::law::LawId::SlidingMode {
            want.retain(|k| *k != other);
        }
        want.sort_unstable();
        assert_eq!(read, want, "{}: {}", path.display(), s.controller.law.name());
        seen.insert(s.controller.law.name());
    }
    assert_eq!(
        seen.len(),
        arm_core::law::LawId::ALL.len(),
        "a shipped scenario per law"
    );
}

#[test]
fn start_and_trajectory_must_lie_within_the_limits() {
    let base = r#"
[arm]
urdf = "robots/panda.urdf"
joints = ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", "panda_joint5", "panda_joint6", "panda_joint7"]
[plant]
q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
[controller]
law = "pd_gravity"
kp = 10.0
kd = 1.0
[trajectory]
kind = "sinusoid"
amplitude = [0.4, 0.3, 0.4, 0.3, 0.5, 0.4, 0.6]
omega_rad_s = [1.0, 1.3, 1.7, 1.1, 2.0, 1.5, 2.3]
offset = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
"#;
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenario.toml");
    let parse = |t: &str| crate::parse(&file, t);
    parse(base).unwrap();
    // The Panda's joint 4 lives in [-3.0718, -0.0698]: q = 0 is outside.
    let e = parse(&base.replace("q0 = [0.0, -0.785, 0.0, -2.356,", "q0 = [0.0, -0.785, 0.0, 0.0,")).unwrap_err();
    assert_eq!(e.key, "plant.q0", "{e}");
    assert!(
        e.reason.contains("joint 4 (panda_joint4)") && e.reason.contains("-0.0698"),
        "{e}"
    );
    assert!(e.line > 1, "{e}");
    // An amplitude that swings joint 4 past its upper limit, and one too fast for joint 1.
    let swing = base
        .replace("amplitude = [0.4, 0.3, 0.4, 0.3,", "amplitude = [0.4, 0.3, 0.4, 2.5,")
        .replace("1.7, 1.1, 2.0", "1.7, 0.5, 2.0");
    let e = parse(&swing).unwrap_err();
    assert_eq!(e.key, "trajectory", "{e}");
    assert!(
        e.reason.contains("q_d of joint 4") && e.reason.contains("outside"),
        "{e}"
    );
    let e = parse(&base.replace("omega_rad_s = [1.0,", "omega_rad_s = [9.0,")).unwrap_err();
    assert!(
        e.reason.contains("q'_d of joint 1") && e.reason.contains("limit 2.175"),
        "{e}"
    );
}

#[test]
fn a_urdf_arm_with_a_body_that_is_not_a_body_is_refused() {
    let text = r#"
[arm]
urdf = "robots/ur5.urdf"
[plant]
q0 = [0.0, -1.0, 1.0, 0.0, 0.0, 0.0]
theta = { "forearm_link.m" = -2.0 }
[controller]
law = "pd_gravity"
kp = 10.0
kd = 1.0
[trajectory]
kind = "hold"
q = [0.0, -1.0, 1.0, 0.0, 0.0, 0.0]
"#;
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenario.toml");
    let e = crate::parse(&file, text).unwrap_err();
    assert_eq!(e.key, "plant.theta", "{e}");
    assert!(
        e.reason
            .contains("body forearm_link (moved by elbow_joint): mass -2 is not positive"),
        "{e}"
    );
    // The same arm with its own inertias loads, without a sweep (every body strictly positive).
    crate::parse(&file, &text.replace("theta = { \"forearm_link.m\" = -2.0 }\n", "")).unwrap();
}

#[test]
fn every_shipped_scenario_gives_its_plant_part() {
    // The plant processes read a scenario's plant part only, skipping the controller's tables:
    // a table the scenario gains ([poses], ...) must be skipped there too.
    let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    for path in crate::files::shipped(&config).unwrap() {
        let s = crate::load(&path).unwrap();
        let p = crate::load_plant_of_scenario(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.plant, s.plant, "{}", path.display());
    }
}
