//! Merging is exact: a random arm whose bodies are clouds of point masses loads to the same ten
//! parameters whether each body is one link (its inertia summed here, by the textbook sums over
//! the points) or one link per point hung on fixed joints at random poses; and composing the
//! fixed joints between two actuated ones gives the same placement as writing it in one origin.

mod common;

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use proptest::prelude::*;
use urdf_model::{load_str, rpy, LoadOptions};

/// A pose as URDF writes it: xyz and rpy.
type Pose = ([f64; 3], [f64; 3]);

/// A random rigid pose: xyz in a 1 m box, any roll-pitch-yaw.
fn pose() -> impl Strategy<Value = Pose> {
    (prop::array::uniform3(-0.5..0.5f64), prop::array::uniform3(-3.1..3.1f64))
}

fn iso((xyz, r): &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(Vector3::from(*xyz).into(), rpy(r[0], r[1], r[2]))
}

fn origin((xyz, r): &Pose) -> String {
    format!(
        "<origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>",
        xyz[0], xyz[1], xyz[2], r[0], r[1], r[2]
    )
}

/// A body: point masses (kg, position in the body frame) and, for each, the pose of the fixed
/// link that carries it in the split version.
#[derive(Debug, Clone)]
struct Body {
    points: Vec<(f64, [f64; 3], Pose)>,
    /// The joint's origin (from the previous body) and axis.
    joint: Pose,
    axis: [f64; 3],
}

fn body() -> impl Strategy<Value = Body> {
    (
        prop::collection::vec((0.1..3.0f64, prop::array::uniform3(-0.4..0.4f64), pose()), 1..4),
        pose(),
        prop::array::uniform3(-1.0..1.0f64).prop_filter("a usable axis", |a| Vector3::from(*a).norm() > 0.1),
    )
        .prop_map(|(points, joint, axis)| Body { points, joint, axis })
}

/// The one-link-per-body URDF: each body's points summed into one inertial about their centre
/// of mass: m = sum m_k, c = sum m_k p_k / m, I_c = sum m_k (|r_k|^2 1 - r_k r_k^T), r_k = p_k - c.
fn whole(bodies: &[Body]) -> String {
    let mut s = String::from("<robot name=\"whole\">\n<link name=\"b0\"/>\n");
    for (i, b) in bodies.iter().enumerate() {
        let m: f64 = b.points.iter().map(|p| p.0).sum();
        let c = b
            .points
            .iter()
            .map(|(mk, p, _)| *mk * Vector3::from(*p))
            .sum::<Vector3<f64>>()
            / m;
        let mut i_c = Matrix3::zeros();
        for (mk, p, _) in &b.points {
            let r = Vector3::from(*p) - c;
            i_c += *mk * (r.dot(&r) * Matrix3::identity() - r * r.transpose());
        }
        s += &format!(
            "<link name=\"b{}\"><inertial><origin xyz=\"{} {} {}\"/><mass value=\"{m}\"/>\
             <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>\
             </inertial></link>\n",
            i + 1,
            c.x,
            c.y,
            c.z,
            i_c[(0, 0)],
            i_c[(0, 1)],
            i_c[(0, 2)],
            i_c[(1, 1)],
            i_c[(1, 2)],
            i_c[(2, 2)]
        );
        s += &joint(i, b, &format!("b{i}"), &origin(&b.joint));
    }
    s + "</robot>\n"
}

fn joint(i: usize, b: &Body, parent: &str, origin: &str) -> String {
    format!(
        "<joint name=\"j{}\" type=\"continuous\"><parent link=\"{parent}\"/><child link=\"b{}\"/>\
         {origin}<axis xyz=\"{} {} {}\"/></joint>\n",
        i + 1,
        i + 1,
        b.axis[0],
        b.axis[1],
        b.axis[2]
    )
}

/// The split URDF: body i's frame link is massless; each point is a link of its own on a
/// fixed joint at its random pose, the point given in that link's frame; and joint i+1 hangs
/// from the last point's link, its origin re-expressed there.
fn split(bodies: &[Body]) -> String {
    let mut s = String::from("<robot name=\"split\">\n<link name=\"b0\"/>\n");
    let mut parent = (String::from("b0"), Isometry3::identity());
    for (i, b) in bodies.iter().enumerate() {
        let o = parent.1.inverse() * iso(&b.joint);
        let (xyz, r) = (o.translation.vector, o.rotation.euler_angles());
        s += &joint(i, b, &parent.0, &origin(&([xyz.x, xyz.y, xyz.z], [r.0, r.1, r.2])));
        s += &format!("<link name=\"b{}\"/>\n", i + 1);
        for (k, (mk, p, pose)) in b.points.iter().enumerate() {
            let x = iso(pose);
            let local = x.inverse() * Point3::from(*p);
            let name = format!("b{}p{k}", i + 1);
            s += &format!(
                "<link name=\"{name}\"><inertial><origin xyz=\"{} {} {}\" rpy=\"0.3 -0.2 1\"/>\
                 <mass value=\"{mk}\"/><inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" \
                 iyz=\"0\" izz=\"0\"/></inertial></link>\n\
                 <joint name=\"f{}_{k}\" type=\"fixed\"><parent link=\"b{}\"/>\
                 <child link=\"{name}\"/>{}</joint>\n",
                local.x,
                local.y,
                local.z,
                i + 1,
                i + 1,
                origin(pose)
            );
            parent = (name, x);
        }
    }
    s + "</robot>\n"
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn split_bodies_merge_to_the_whole(bodies in prop::collection::vec(body(), 1..=rbd::MAX_DOF)) {
        let file = std::path::Path::new("random.urdf");
        let a = load_str(&whole(&bodies), file, &LoadOptions::default()).unwrap().model;
        let b = load_str(&split(&bodies), file, &LoadOptions::default()).unwrap().model;
        prop_assert_eq!(a.dof(), bodies.len());
        let d = common::max_abs_diff(&a.pi(), &b.pi());
        prop_assert!(d < 1e-12, "|pi_whole - pi_split| = {:e}", d);
        for (ja, jb) in a.joints.iter().zip(&b.joints) {
            prop_assert!((ja.axis - jb.axis).norm() < 1e-15);
            prop_assert!((ja.axis.norm() - 1.0).abs() < 1e-15);
            let (pa, pb) = (ja.placement, jb.placement);
            prop_assert!((pa.translation.vector - pb.translation.vector).norm() < 1e-12);
            prop_assert!(pa.rotation.angle_to(&pb.rotation) < 1e-12);
        }
        // And so are the dynamics: M(q) of both at a state that turns every joint.
        let q: Vec<f64> = (0..a.dof()).map(|i| 0.7 * i as f64 - 1.0).collect();
        let (ma, mb) = (common::mass_matrix(&a, &q), common::mass_matrix(&b, &q));
        prop_assert!((ma - mb).abs().max() < 1e-10);
    }
}
