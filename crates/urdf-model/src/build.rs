//! From the URDF tree to the serial model: bodies rigidly attached to an actuated body (through
//! fixed joints, or movable joints locked at a position) merge into it; placements compose.

use std::collections::HashMap;

use nalgebra::{Isometry3, Vector3};
use rbd::{Inertial, Joint, JointKind, Limits, SerialModel, MAX_DOF};
use urdf_rs::JointType;

use crate::error::{Source, UrdfError};
use crate::inertia::{check_inertia, in_frame, tensor, InertiaDefect};
use crate::pose::{motion, origin};
use crate::tree::{is_movable, Tree};
use crate::{Frame, LoadOptions, UrdfArm};

/// Numbers as a person would write them in the file: 0, -1, 0.25, 1.5e-7.
fn num(x: f64) -> String {
    if x == 0.0 || (1e-4..1e15).contains(&x.abs()) || !x.is_finite() {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn vec3(v: &[f64; 3]) -> String {
    format!("{} {} {}", num(v[0]), num(v[1]), num(v[2]))
}

pub(crate) fn build(robot: &urdf_rs::Robot, src: &Source<'_>, opts: &LoadOptions) -> Result<UrdfArm, UrdfError> {
    let tree = Tree::new(robot, src)?;
    // Every joint: a supported type and a usable axis, wherever it is.
    let mut axes = vec![Vector3::zeros(); robot.joints.len()];
    for (i, j) in robot.joints.iter().enumerate() {
        let jpath = [("joint", Some(j.name.as_str()))];
        match j.joint_type {
            JointType::Floating | JointType::Planar | JointType::Spherical => {
                let t = format!("{:?}", j.joint_type).to_lowercase();
                return Err(src.error(
                    &jpath,
                    format!("joint \"{}\": type=\"{t}\"", j.name),
                    format!(
                        "{t} joints are not supported: a serial arm has revolute, continuous, \
                         prismatic and fixed joints"
                    ),
                ));
            }
            JointType::Fixed => continue,
            _ => {}
        }
        let a = Vector3::from(*j.axis.xyz);
        let n = a.norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(src.error(
                &[jpath[0], ("axis", None)],
                format!("joint \"{}\": <axis xyz=\"{}\">", j.name, vec3(&j.axis.xyz)),
                "axis must be non-zero and finite".into(),
            ));
        }
        axes[i] = a / n;
    }
    let chain = tree.chain(opts.joints.as_deref(), src)?;
    if chain.is_empty() {
        return Err(src.plain("", "no movable joint: nothing to actuate".into()));
    }
    if chain.len() > MAX_DOF {
        return Err(src.plain(
            if opts.joints.is_some() { "joints" } else { "" },
            format!(
                "{} actuated joints; at most {MAX_DOF} are supported (name the chain with \
                 `joints` and lock the rest)",
                chain.len()
            ),
        ));
    }
    for &j in &chain {
        if let Some(m) = &tree.joint(j).mimic {
            let name = &tree.joint(j).name;
            return Err(src.error(
                &[("joint", Some(name)), ("mimic", None)],
                format!("joint \"{name}\": <mimic joint=\"{}\">", m.joint),
                "a mimic (coupled) joint cannot be actuated".into(),
            ));
        }
    }
    let locked = locked_positions(&tree, &chain, opts, src)?;

    // Each link's owner (0 = the base, k = body k) and its pose in the owner's frame.
    let n_links = robot.links.len();
    let mut owner = vec![0usize; n_links];
    let mut pose = vec![Isometry3::identity(); n_links];
    let mut placements = vec![Isometry3::identity(); chain.len()];
    for &j in &tree.order {
        let (p, c) = (tree.parent_link(j), tree.child_link(j));
        let x_joint = pose[p] * origin(&tree.joint(j).origin);
        if let Some(k) = chain.iter().position(|&a| a == j) {
            debug_assert_eq!(owner[p], k, "the chain is ordered from the base");
            placements[k] = x_joint;
            owner[c] = k + 1;
            pose[c] = Isometry3::identity();
        } else {
            owner[c] = owner[p];
            let q = locked.get(&j).copied().unwrap_or(0.0);
            let prismatic = tree.joint(j).joint_type == JointType::Prismatic;
            pose[c] = if is_movable(tree.joint(j)) {
                x_joint * motion(prismatic, &axes[j], q)
            } else {
                x_joint
            };
        }
    }

    let mut bodies = vec![Inertial { pi: [0.0; 10] }; chain.len()];
    let mut warnings = Vec::new();
    for (l, link) in robot.links.iter().enumerate() {
        let (m, i_c) = link_inertial(link, src, opts.allow_triangle_violation, &mut warnings)?;
        if owner[l] > 0 {
            let com = pose[l] * origin(&link.inertial.origin);
            bodies[owner[l] - 1] = bodies[owner[l] - 1].plus(&in_frame(m, &i_c, &com));
        }
    }

    let mut joints = Vec::with_capacity(chain.len());
    for (k, &j) in chain.iter().enumerate() {
        let uj = tree.joint(j);
        let (viscous, coulomb) = friction(uj, src)?;
        joints.push(Joint {
            name: uj.name.clone(),
            kind: if uj.joint_type == JointType::Prismatic {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            },
            axis: axes[j],
            placement: placements[k],
            limits: limits(uj, src)?,
            viscous,
            coulomb,
            body_name: uj.child.link.clone(),
            inertial: bodies[k],
        });
    }
    let model = SerialModel {
        name: robot.name.clone(),
        joints,
        gravity: Vector3::new(0.0, 0.0, -9.81),
    };
    model.check().map_err(|e| src.plain("", e))?;
    let frames = robot
        .links
        .iter()
        .enumerate()
        .map(|(l, link)| Frame {
            name: link.name.clone(),
            body: owner[l].checked_sub(1),
            placement: pose[l],
        })
        .collect();
    let locked = tree
        .movable()
        .into_iter()
        .filter(|j| !chain.contains(j))
        .map(|j| (tree.joint(j).name.clone(), locked.get(&j).copied().unwrap_or(0.0)))
        .collect();
    Ok(UrdfArm {
        model,
        frames,
        locked,
        warnings,
    })
}

/// The position of every movable joint outside the chain: from the options, else from the joint
/// it mimics (q = multiplier q_master + offset), else 0; checked against the joint's limits.
fn locked_positions(
    tree: &Tree<'_>,
    chain: &[usize],
    opts: &LoadOptions,
    src: &Source<'_>,
) -> Result<HashMap<usize, f64>, UrdfError> {
    let mut given = HashMap::new();
    for (name, q) in &opts.locked {
        let Some(&j) = tree.joint_index.get(name.as_str()) else {
            return Err(src.plain("locked", format!("unknown joint \"{name}\"")));
        };
        if !is_movable(tree.joint(j)) {
            return Err(src.plain(
                "locked",
                format!("joint \"{name}\" is fixed; only movable joints are locked"),
            ));
        }
        if chain.contains(&j) {
            return Err(src.plain(
                "locked",
                format!("joint \"{name}\" is actuated; it cannot also be locked"),
            ));
        }
        if !q.is_finite() || given.insert(j, *q).is_some() {
            return Err(src.plain(
                "locked",
                format!("joint \"{name}\": a position must be finite and given once"),
            ));
        }
    }
    let mut out = HashMap::new();
    for j in tree.movable() {
        if chain.contains(&j) {
            continue;
        }
        let uj = tree.joint(j);
        let q = match (given.get(&j), &uj.mimic) {
            (Some(&q), _) => q,
            (None, Some(m)) => {
                let Some(&master) = tree.joint_index.get(m.joint.as_str()) else {
                    return Err(src.error(
                        &[("joint", Some(&uj.name)), ("mimic", None)],
                        format!("joint \"{}\": <mimic joint=\"{}\">", uj.name, m.joint),
                        "no such joint".into(),
                    ));
                };
                if chain.contains(&master) {
                    return Err(src.error(
                        &[("joint", Some(&uj.name)), ("mimic", None)],
                        format!("joint \"{}\": <mimic joint=\"{}\">", uj.name, m.joint),
                        "mimics an actuated joint: coupled joints are not supported".into(),
                    ));
                }
                let q_master = given.get(&master).copied().unwrap_or(0.0);
                m.multiplier.unwrap_or(1.0) * q_master + m.offset.unwrap_or(0.0)
            }
            (None, None) => 0.0,
        };
        let l = &uj.limit;
        if uj.joint_type != JointType::Continuous && l.lower < l.upper && !(l.lower..=l.upper).contains(&q) {
            return Err(src.plain(
                "locked",
                format!(
                    "joint \"{}\" locked at {} is outside its limits [{}, {}]",
                    uj.name,
                    num(q),
                    num(l.lower),
                    num(l.upper)
                ),
            ));
        }
        out.insert(j, q);
    }
    Ok(out)
}

/// A link's mass and inertia about its centre of mass (in its `<inertial><origin>` frame),
/// checked: a missing `<inertial>` is a massless link.
fn link_inertial(
    link: &urdf_rs::Link,
    src: &Source<'_>,
    allow_triangle: bool,
    warnings: &mut Vec<String>,
) -> Result<(f64, nalgebra::Matrix3<f64>), UrdfError> {
    let lname = link.name.as_str();
    let m = link.inertial.mass.value;
    if !(m.is_finite() && m >= 0.0) {
        return Err(src.error(
            &[("link", Some(lname)), ("inertial", None), ("mass", None)],
            format!("link \"{lname}\": <inertial><mass value=\"{}\">", num(m)),
            "mass must be >= 0 and finite".into(),
        ));
    }
    let o = &link.inertial.origin;
    if !o.xyz.iter().chain(o.rpy.iter()).all(|x| x.is_finite()) {
        return Err(src.error(
            &[("link", Some(lname)), ("inertial", None), ("origin", None)],
            format!(
                "link \"{lname}\": <inertial><origin xyz=\"{}\" rpy=\"{}\">",
                vec3(&o.xyz),
                vec3(&o.rpy)
            ),
            "must be finite".into(),
        ));
    }
    let i = &link.inertial.inertia;
    let i_c = tensor(i);
    if let Err(d) = check_inertia(&i_c) {
        let e = src.error(
            &[("link", Some(lname)), ("inertial", None), ("inertia", None)],
            format!(
                "link \"{lname}\": <inertial><inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" \
                 iyz=\"{}\" izz=\"{}\">",
                num(i.ixx),
                num(i.ixy),
                num(i.ixz),
                num(i.iyy),
                num(i.iyz),
                num(i.izz)
            ),
            d.to_string(),
        );
        match d {
            InertiaDefect::Triangle(_) if allow_triangle => warnings.push(e.to_string()),
            _ => return Err(e),
        }
    }
    Ok((m, i_c))
}

/// `<limit>` as the arm's limits. URDF 1.0 has no way to say "no limit" and its parsers read a
/// missing effort or velocity as 0, which would forbid all motion: 0 reads as "not given".
fn limits(j: &urdf_rs::Joint, src: &Source<'_>) -> Result<Limits, UrdfError> {
    let l = &j.limit;
    let ctx = |attrs: String| format!("joint \"{}\": <limit {attrs}>", j.name);
    let path = [("joint", Some(j.name.as_str())), ("limit", None)];
    let mut out = Limits::default();
    for (name, v, slot) in [
        ("velocity", l.velocity, &mut out.qd_max),
        ("effort", l.effort, &mut out.tau_max),
    ] {
        if v.is_nan() || v < 0.0 {
            return Err(src.error(
                &path,
                ctx(format!("{name}=\"{}\"", num(v))),
                format!("{name} must be >= 0"),
            ));
        }
        if v > 0.0 {
            *slot = v;
        }
    }
    if j.joint_type != JointType::Continuous {
        if l.lower.is_nan() || l.upper.is_nan() || l.lower >= l.upper {
            return Err(src.error(
                &path,
                ctx(format!("lower=\"{}\" upper=\"{}\"", num(l.lower), num(l.upper))),
                "lower must be below upper (a revolute or prismatic joint needs its range; a \
                 revolute joint without one is type=\"continuous\")"
                    .into(),
            ));
        }
        (out.q_min, out.q_max) = (l.lower, l.upper);
    }
    Ok(out)
}

/// `<dynamics damping friction>`: viscous and Coulomb friction (tau_f = F_v q' + F_c sign q').
fn friction(j: &urdf_rs::Joint, src: &Source<'_>) -> Result<(f64, f64), UrdfError> {
    let Some(d) = &j.dynamics else {
        return Ok((0.0, 0.0));
    };
    for (name, v) in [("damping", d.damping), ("friction", d.friction)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(src.error(
                &[("joint", Some(j.name.as_str())), ("dynamics", None)],
                format!("joint \"{}\": <dynamics {name}=\"{}\">", j.name, num(v)),
                format!("{name} must be >= 0 and finite"),
            ));
        }
    }
    Ok((d.damping, d.friction))
}
