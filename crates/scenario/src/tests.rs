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
    assert_eq!(s.controller.get("gamma"), &[10.0, 10.0]);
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
