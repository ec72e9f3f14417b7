//! Every way a URDF can fail to be a serial arm gives one message naming the file, the line and
//! column of the element, the element and attribute, and the reason; never a panic.

use std::path::PathBuf;

use urdf_model::{load, load_arm, LoadOptions, UrdfError};

/// A 2-DOF arm; the tests break one thing each. Line numbers matter: the messages carry them.
const GOOD: &str = r#"<robot name="t">
  <link name="base"/>
  <link name="l1">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="l2">
    <inertial>
      <mass value="2"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="20" velocity="3"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>
</robot>
"#;

/// A third link on a branch from l1, for the tests of chains and locking.
const BRANCH: &str = r#"  <link name="l3">
    <inertial>
      <origin xyz="0 0.2 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="other" type="revolute">
    <parent link="l1"/>
    <child link="l3"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
"#;

fn with_branch() -> String {
    GOOD.replace("</robot>\n", BRANCH)
}

/// Writes `text` to a file of its own and loads it.
fn try_load(test: &str, text: &str, opts: &LoadOptions) -> (Result<urdf_model::UrdfArm, UrdfError>, PathBuf) {
    let dir = std::env::temp_dir().join(format!("urdf-model-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.urdf");
    std::fs::write(&path, text).unwrap();
    let r = load_arm(&path, opts);
    std::fs::remove_dir_all(&dir).unwrap();
    (r, path)
}

/// The message, with the temporary directory cut off the file name.
fn error(test: &str, text: &str, opts: &LoadOptions) -> String {
    let (r, path) = try_load(test, text, opts);
    let e = r.expect_err("the file must be refused");
    assert_eq!(e.file, path);
    e.to_string().replacen(&path.display().to_string(), "bad.urdf", 1)
}

fn chain(names: &[&str]) -> LoadOptions {
    LoadOptions {
        joints: Some(names.iter().map(|s| s.to_string()).collect()),
        ..Default::default()
    }
}

#[test]
fn the_good_arm_loads() {
    let (r, _) = try_load("good", GOOD, &LoadOptions::default());
    let m = r.unwrap().model;
    assert_eq!(m.dof(), 2);
    let e = &m.joints[1];
    assert_eq!((e.viscous, e.coulomb), (0.1, 0.2));
    assert_eq!(
        (e.limits.q_min, e.limits.q_max, e.limits.qd_max, e.limits.tau_max),
        (-2.0, 2.0, 3.0, 20.0)
    );
    assert_eq!(e.placement.translation.vector.z, 0.5);
}

#[test]
fn what_the_loader_does_not_read_is_ignored() {
    // Namespaces and their attributes, visuals, transmissions and Gazebo tags (whose <joint>
    // is not a joint), as real robot files have them.
    let t = GOOD
        .replace(
            r#"<robot name="t">"#,
            r#"<?xml version="1.0"?>
<robot xmlns:drake="http://drake.mit.edu" name="t">"#,
        )
        .replace(
            r#"<limit lower="-2" upper="2" effort="20" velocity="3"/>"#,
            r#"<limit drake:acceleration="8.5" lower="-2" upper="2" effort="20" velocity="3"/>"#,
        )
        .replace(
            "  </link>\n  <link name=\"l2\">",
            r#"    <visual><origin xyz="0 0 0"/><geometry><mesh filename="package://x/l1.obj"/></geometry></visual>
  </link>
  <link name="l2">"#,
        )
        .replace(
            "</robot>",
            r#"  <transmission name="tr"><joint name="elbow"><hardwareInterface>E</hardwareInterface></joint></transmission>
  <gazebo reference="l1"><mu1>0.2</mu1></gazebo>
</robot>"#,
        );
    let (r, _) = try_load("ignored", &t, &LoadOptions::default());
    let a = r.unwrap().model;
    let (b, _) = try_load("plain", GOOD, &LoadOptions::default());
    assert_eq!(a, b.unwrap().model);
}

#[test]
fn zero_axis() {
    let t = GOOD.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 0 0"/>"#);
    assert_eq!(
        error("axis", &t, &LoadOptions::default()),
        r#"bad.urdf:26:5: joint "elbow": <axis xyz="0 0 0">: axis must be non-zero and finite"#
    );
}

#[test]
fn negative_mass() {
    let t = GOOD.replace(r#"<mass value="2"/>"#, r#"<mass value="-1"/>"#);
    assert_eq!(
        error("mass", &t, &LoadOptions::default()),
        r#"bad.urdf:12:7: link "l2": <inertial><mass value="-1">: mass must be >= 0 and finite"#
    );
}

#[test]
fn inertia_not_positive_semi_definite() {
    let t = GOOD.replace(r#"ixx="0.02" ixy="0""#, r#"ixx="0.02" ixy="0.05""#);
    let e = error("psd", &t, &LoadOptions::default());
    assert!(
        e.starts_with(
            r#"bad.urdf:13:7: link "l2": <inertial><inertia ixx="0.02" ixy="0.05" ixz="0" iyy="0.02" iyz="0" izz="0.02">: inertia about the centre of mass must be positive semi-definite (principal moments -3.000000e-2,"#
        ),
        "{e}"
    );
}

#[test]
fn inertia_violating_the_triangle_inequality_is_refused_or_warned_about() {
    let t = GOOD.replace(r#"iyz="0" izz="0.02""#, r#"iyz="0" izz="0.05""#);
    let e = error("triangle", &t, &LoadOptions::default());
    assert!(
        e.starts_with(
            r#"bad.urdf:13:7: link "l2": <inertial><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.05">: inertia violates the triangle inequality: principal moments 2.000000e-2 + 2.000000e-2 < 5.000000e-2"#
        ),
        "{e}"
    );
    let opts = LoadOptions {
        allow_triangle_violation: true,
        ..Default::default()
    };
    let (r, _) = try_load("triangle-ok", &t, &opts);
    let arm = r.unwrap();
    assert_eq!(arm.warnings.len(), 1);
    assert!(arm.warnings[0].contains(r#"link "l2""#));
    assert_eq!(arm.model.joints[1].inertial.pi[9], 0.05);
}

#[test]
fn unknown_joint_in_the_chain() {
    assert_eq!(
        error("unknown", GOOD, &chain(&["shoulder", "wrist"])),
        r#"bad.urdf: joints: unknown joint "wrist"; the movable joints are "shoulder", "elbow""#
    );
}

#[test]
fn chain_out_of_order_or_across_branches() {
    assert_eq!(
        error("order", GOOD, &chain(&["elbow", "shoulder"])),
        r#"bad.urdf: joints: "shoulder" comes before "elbow" from the base: list the chain from the base outwards"#
    );
    assert_eq!(
        error("across", &with_branch(), &chain(&["elbow", "other"])),
        r#"bad.urdf: joints: "elbow" and "other" are on different branches of the tree"#
    );
}

#[test]
fn a_branching_tree_needs_its_chain_named_and_the_rest_is_locked() {
    assert_eq!(
        error("branch", &with_branch(), &LoadOptions::default()),
        r#"bad.urdf: the movable joints do not form one chain ("elbow" and "other" are on different branches); name the actuated chain with `joints`, e.g. joints = ["shoulder"] (the movable joints before the branch)"#
    );
    // Named, the branch is locked at 0 and l3 joins body 1, l1's: masses add, and the first
    // moment gains l3's 0.5 kg at (0, 0.2, 0).
    let (r, _) = try_load("branch-ok", &with_branch(), &chain(&["shoulder", "elbow"]));
    let arm = r.unwrap();
    assert_eq!(arm.locked, vec![("other".to_string(), 0.0)]);
    let b1 = arm.model.joints[0].inertial;
    assert_eq!(b1.mass(), 1.5);
    assert!((b1.first_moment() - nalgebra::Vector3::new(0.0, 0.1, 0.1)).norm() < 1e-15);
    assert_eq!(arm.frame("l3").unwrap().body, Some(0));
    assert_eq!(arm.frame("base").unwrap().body, None);
}

#[test]
fn locked_positions_are_checked() {
    let opts = |name: &str, q: f64| LoadOptions {
        locked: vec![(name.to_string(), q)],
        ..chain(&["shoulder", "elbow"])
    };
    let t = with_branch();
    assert_eq!(
        error("locked-range", &t, &opts("other", 3.0)),
        r#"bad.urdf: locked: joint "other" locked at 3 is outside its limits [-1, 1]"#
    );
    assert_eq!(
        error("locked-unknown", &t, &opts("nope", 0.0)),
        r#"bad.urdf: locked: unknown joint "nope""#
    );
    assert_eq!(
        error("locked-actuated", &t, &opts("elbow", 0.0)),
        r#"bad.urdf: locked: joint "elbow" is actuated; it cannot also be locked"#
    );
    // A locked joint turns what hangs from it: l3's centre of mass, (0, 0.2, 0) at 0, turns
    // about x with it.
    let (r, _) = try_load("locked-ok", &t, &opts("other", 0.5));
    let arm = r.unwrap();
    assert_eq!(arm.locked, vec![("other".to_string(), 0.5)]);
    let h = arm.model.joints[0].inertial.first_moment();
    let l1 = nalgebra::Vector3::new(0.0, 0.0, 0.1); // l1: 1 kg at (0, 0, 0.1)
    let l3 = 0.5 * nalgebra::Vector3::new(0.0, 0.2 * 0.5f64.cos(), 0.2 * 0.5f64.sin());
    assert!((h - l1 - l3).norm() < 1e-15, "{h}");
}

#[test]
fn a_mimic_joint_follows_its_locked_master_and_cannot_be_actuated() {
    let t = with_branch().replace(
        "</robot>\n",
        r#"  <link name="l4"/>
  <joint name="other2" type="revolute">
    <parent link="l1"/>
    <child link="l4"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="other" multiplier="-2" offset="0.1"/>
  </joint>
</robot>
"#,
    );
    let opts = LoadOptions {
        locked: vec![("other".to_string(), 0.3)],
        ..chain(&["shoulder", "elbow"])
    };
    let (r, _) = try_load("mimic", &t, &opts);
    let locked = r.unwrap().locked;
    assert_eq!(locked[0], ("other".to_string(), 0.3));
    assert_eq!(locked[1].0, "other2");
    assert!((locked[1].1 - (-2.0 * 0.3 + 0.1)).abs() < 1e-15);
    let e = error("mimic-actuated", &t, &chain(&["shoulder", "other2"]));
    assert_eq!(
        e,
        r#"bad.urdf:49:5: joint "other2": <mimic joint="other">: a mimic (coupled) joint cannot be actuated"#
    );
}

#[test]
fn floating_joint() {
    let t = GOOD.replace(r#""elbow" type="revolute""#, r#""elbow" type="floating""#);
    assert_eq!(
        error("floating", &t, &LoadOptions::default()),
        r#"bad.urdf:22:3: joint "elbow": type="floating": floating joints are not supported: a serial arm has revolute, continuous, prismatic and fixed joints"#
    );
}

#[test]
fn limits_without_a_range() {
    let t = GOOD.replace(r#"lower="-2" upper="2""#, r#"lower="2" upper="-2""#);
    assert_eq!(
        error("range", &t, &LoadOptions::default()),
        r#"bad.urdf:27:5: joint "elbow": <limit lower="2" upper="-2">: lower must be below upper (a revolute or prismatic joint needs its range; a revolute joint without one is type="continuous")"#
    );
    // URDF 1.0 reads a missing <limit> as all zeros: refused the same way, pointing at the
    // joint; as a continuous joint it loads, unlimited.
    let t = GOOD.replace(
        "    <limit lower=\"-2\" upper=\"2\" effort=\"20\" velocity=\"3\"/>\n",
        "",
    );
    assert_eq!(
        error("no-limit", &t, &LoadOptions::default()),
        r#"bad.urdf:22:3: joint "elbow": <limit lower="0" upper="0">: lower must be below upper (a revolute or prismatic joint needs its range; a revolute joint without one is type="continuous")"#
    );
    let t = t.replace(r#""elbow" type="revolute""#, r#""elbow" type="continuous""#);
    let (r, _) = try_load("continuous", &t, &LoadOptions::default());
    let l = r.unwrap().model.joints[1].limits;
    assert!(l.q_min.is_infinite() && l.q_max.is_infinite() && l.qd_max.is_infinite() && l.tau_max.is_infinite());
}

#[test]
fn negative_friction() {
    let t = GOOD.replace(r#"damping="0.1""#, r#"damping="-0.1""#);
    assert_eq!(
        error("damping", &t, &LoadOptions::default()),
        r#"bad.urdf:28:5: joint "elbow": <dynamics damping="-0.1">: damping must be >= 0 and finite"#
    );
}

#[test]
fn not_a_tree() {
    let t = GOOD.replace(r#"<parent link="l1"/>"#, r#"<parent link="l9"/>"#);
    assert_eq!(
        error("parent", &t, &LoadOptions::default()),
        r#"bad.urdf:23:5: joint "elbow": <parent link="l9">: no such link"#
    );
    let t = GOOD.replace(r#"<child link="l2"/>"#, r#"<child link="l1"/>"#);
    assert_eq!(
        error("child", &t, &LoadOptions::default()),
        r#"bad.urdf:24:5: joint "elbow": <child link="l1">: link "l1" is already the child of joint "shoulder": a URDF is a tree"#
    );
    let start = GOOD.find(r#"  <joint name="elbow""#).unwrap();
    let end = GOOD.find("</robot>").unwrap();
    let t = format!("{}{}", &GOOD[..start], &GOOD[end..]);
    assert_eq!(
        error("roots", &t, &LoadOptions::default()),
        "bad.urdf: 2 root links (base, l2): a URDF tree has one"
    );
}

#[test]
fn more_joints_than_max_dof() {
    let mut t = String::from("<robot name=\"long\">\n  <link name=\"l0\"/>\n");
    for i in 1..=8 {
        t += &format!(
            "  <link name=\"l{i}\"/>\n  <joint name=\"j{i}\" type=\"continuous\">\n    \
             <parent link=\"l{}\"/>\n    <child link=\"l{i}\"/>\n  </joint>\n",
            i - 1
        );
    }
    t += "</robot>\n";
    assert_eq!(
        error("long", &t, &LoadOptions::default()),
        "bad.urdf: 8 actuated joints; at most 7 are supported (name the chain with `joints` and lock the rest)"
    );
}

#[test]
fn not_xml_or_not_a_urdf() {
    let e = error("xml", "<robot name=\"t\"><link name=\"a\">\n", &LoadOptions::default());
    assert!(e.starts_with("bad.urdf: not a valid URDF: "), "{e}");
    let t = GOOD.replace(r#"<mass value="2"/>"#, r#"<mass value="heavy"/>"#);
    assert_eq!(
        error("number", &t, &LoadOptions::default()),
        r#"bad.urdf:12:7: link "l2": <inertial><mass value="heavy">: not a number"#
    );
    let t = GOOD.replace(r#"<origin xyz="0 0 0.5"/>"#, r#"<origin xyz="0 0.5"/>"#);
    assert_eq!(
        error("count", &t, &LoadOptions::default()),
        r#"bad.urdf:25:5: joint "elbow": <origin xyz="0 0.5">: expected 3 numbers, found 2"#
    );
}

#[test]
fn missing_attributes_and_elements_and_unknown_types() {
    let t = GOOD.replace(r#" effort="20" velocity="3""#, r#" effort="20""#);
    assert_eq!(
        error("velocity", &t, &LoadOptions::default()),
        r#"bad.urdf:27:5: joint "elbow": <limit>: missing attribute velocity"#
    );
    let t = GOOD.replace("    <parent link=\"l1\"/>\n", "");
    assert_eq!(
        error("no-parent", &t, &LoadOptions::default()),
        r#"bad.urdf:22:3: joint "elbow": missing <parent>"#
    );
    let t = GOOD.replace(r#""elbow" type="revolute""#, r#""elbow" type="hinge""#);
    assert_eq!(
        error("hinge", &t, &LoadOptions::default()),
        r#"bad.urdf:22:3: joint "elbow": type="hinge": unknown joint type; expected one of revolute, continuous, prismatic, fixed, floating, planar, spherical"#
    );
}

#[test]
fn missing_file() {
    let path = std::env::temp_dir().join("urdf-model-no-such-dir/nope.urdf");
    let e = load(&path, &LoadOptions::default()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: cannot read: No such file or directory (os error 2)",
            path.display()
        )
    );
}

#[test]
fn a_path_to_something_endless_is_an_error_not_a_process_that_grows() {
    let dir = std::env::temp_dir().join(format!("urdf-zero-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("zero.urdf");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    let e = urdf_model::load(&link, &urdf_model::LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("larger than 64 MiB"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
