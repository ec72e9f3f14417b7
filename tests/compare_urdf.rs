//! The Panda and UR5 comparison sets through `armctl compare` (lockstep, every run its own
//! plant-sim-node and controller-node): Slotine-Li adapting from the wrong URDF inertias tracks
//! at least 10x better than computed torque on the same wrong model, on both arms.
//!
//! Shortened for a debug build: each run lasts 2 s instead of 10 s and the payload lands at
//! t = 1 s instead of 5 s, so the tail (the last 20 %, 1.6-2.0 s) still comes after it.
//! The shipped 10 s runs give larger ratios (docs/COMPARISON.md).

mod common;
use common::*;
use std::path::Path;
use std::process::Command;

/// Copy a shipped scenario of `set` with its URDF path made absolute and the payload at 1 s.
fn shortened(set: &str, law: &str, into: &Path) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("config/experiments").join(set).join(format!("{law}.toml"));
    let text = std::fs::read_to_string(&src).unwrap();
    for needle in ["urdf = \"../../../robots/", "payload = { at_s = 5.0,"] {
        assert_eq!(text.matches(needle).count(), 1, "{}: {needle:?}", src.display());
    }
    let text = text
        .replace(
            "urdf = \"../../../robots/",
            &format!("urdf = \"{}/", root.join("robots").display()),
        )
        .replace("payload = { at_s = 5.0,", "payload = { at_s = 1.0,");
    std::fs::write(into.join(format!("{set}_{law}.toml")), text).unwrap();
}

fn worst(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

#[test]
fn adaptive_beats_computed_torque_with_the_same_wrong_urdf_model_tenfold() {
    let dir = out_dir("compare-urdf");
    let sets = dir.join("sets");
    std::fs::create_dir_all(&sets).unwrap();
    let arms = [("panda_compare", "panda", 7), ("ur5_compare", "ur5", 6)];
    for (set, _, _) in arms {
        for law in ["slotine_li", "computed_torque"] {
            shortened(set, law, &sets);
        }
    }
    let out = dir.join("report");
    let child = Command::new(ARMCTL)
        .arg("compare")
        .arg(&sets)
        .args(["--duration", "2", "--jobs", "2", "--title", "urdf arms", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    for k in 0..4 {
        assert_no_leftovers(&format!("cmp-{pid}-{k}"));
    }

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    let find = |name: &str| {
        let r = runs
            .iter()
            .find(|r| r["scenario"] == name)
            .unwrap_or_else(|| panic!("no run {name} in {report}"));
        let s = read_summary(&out.join(r["run_dir"].as_str().unwrap()));
        assert_eq!(s.duration_s, 2.0, "{name}");
        assert_eq!(s.tracking.tail_start_s, 1.6, "{name}");
        assert_eq!(s.safety.entered_safe, 0, "{name}: {:?}", s.safety);
        assert_eq!(s.safety.torque_clipped_ticks, 0, "{name}: {:?}", s.safety);
        s
    };
    for (_, arm, dof) in arms {
        let adaptive = find(&format!("{arm}_cmp_slotine_li"));
        let ct = find(&format!("{arm}_cmp_computed_torque"));
        let tail = |s: &records::Summary| s.tracking.tail_max_abs_rad.clone();
        assert_eq!(tail(&adaptive).len(), dof);
        let (e_ad, e_ct) = (worst(&tail(&adaptive)), worst(&tail(&ct)));
        println!(
            "{arm}: tail max |q~| slotine_li {e_ad:.3e} rad, computed_torque {e_ct:.3e} rad, ratio {:.0}",
            e_ct / e_ad
        );
        assert!(
            e_ct >= 10.0 * e_ad,
            "{arm}: adaptive {e_ad:.3e} rad is not 10x better than computed torque {e_ct:.3e} rad"
        );
        // Not 10x better because both fail: the adaptive arm tracks to a few mrad.
        assert!(e_ad < 5e-3, "{arm}: adaptive tail error {e_ad:.3e} rad");
        assert!(adaptive.estimates.adaptive);
        let p = adaptive.estimates.final_.len();
        assert!(p >= 10 * dof, "{arm}: {p} estimates for {dof} links");
        // The same wrong model for both laws, every nonzero parameter 30-50 % off the truth.
        let model = ct.estimates.final_.clone();
        assert_eq!(adaptive.estimates.initial.clone(), model, "{arm}");
        for (k, (m, t)) in model.iter().zip(ct.estimates.truth.clone()).enumerate() {
            let off = if t == 0.0 {
                *m == 0.0
            } else {
                (0.299..=0.501).contains(&(m / t - 1.0).abs())
            };
            assert!(off, "{arm}: parameter {k}: model {m} vs true {t}");
        }

        // Every joint is excited: the measured motion spans at least 0.25 rad on each.
        let (layout, rows) = complete_rows::<records::TraceRow>(
            &out.join("runs").join(format!("{arm}_cmp_slotine_li")).join("trace.csv"),
        );
        assert_eq!(layout.dof, dof);
        for j in 1..=dof {
            let (lo, hi) = rows.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                (lo.min(r.q[j - 1]), hi.max(r.q[j - 1]))
            });
            assert!(hi - lo > 0.25, "{arm}: joint {j} moves only {:.3} rad", hi - lo);
        }
    }
}
