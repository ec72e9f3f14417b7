//! J' and J' q' of a body point: against central differences of J along q', against the
//! second difference of the point's trajectory at q'' = 0, and the two derivations (the spatial
//! velocity pass and the base-frame column derivatives) against each other.

mod common;

use common::*;
use nalgebra::{DVector, Vector3};
use rbd::sample::Rng;
use rbd::{Jacobian, Workspace};

const STATES: usize = 20;

#[test]
fn jacobian_derivative_is_the_rate_of_the_jacobian_and_j_dot_qd_the_bias_acceleration() {
    let h = 1e-6;
    for model in chains(3) {
        let n = model.dof();
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(11);
        for _ in 0..STATES {
            let [q, qd] = [3.0, 2.0].map(|w| vector(&mut rng, n, w));
            let body = (rng.next_u64() % n as u64) as usize;
            let point = rng.vector(0.5);
            let (mut jac, mut jd) = (Jacobian::zeros(), Jacobian::zeros());
            let bias = rbd::jacobian_derivative(&model, &mut ws, &q, &qd, body, &point, &mut jac, &mut jd);
            let mut j0 = Jacobian::zeros();
            rbd::jacobian(&model, &mut ws, &q, body, &point, &mut j0);
            assert_close(jac.as_slice(), j0.as_slice(), 1e-14, "J of jacobian_derivative");
            // J' by central differences of J along q'.
            let q_at = |s: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + s * b).collect() };
            let (mut jp, mut jm) = (Jacobian::zeros(), Jacobian::zeros());
            rbd::jacobian(&model, &mut ws, &q_at(h), body, &point, &mut jp);
            rbd::jacobian(&model, &mut ws, &q_at(-h), body, &point, &mut jm);
            let jd_fd = (jp - jm) / (2.0 * h);
            assert_close(
                jd.as_slice(),
                jd_fd.as_slice(),
                1e-7,
                &format!("{} J' body {body}", model.name),
            );
            // J' q' = the point's classical acceleration along q(t) = q + t q' (q'' = 0):
            // p(t) second difference, and the spatial velocity pass.
            let pos = |ws: &mut Workspace, q: &[f64]| {
                rbd::forward_kinematics(&model, ws, q);
                ws.body_pose(body).act_point(&point)
            };
            let hh = 1e-4;
            let p_dd = (pos(&mut ws, &q_at(hh)) - 2.0 * pos(&mut ws, &q) + pos(&mut ws, &q_at(-hh))) / (hh * hh);
            let jdqd = jd.columns(0, n) * DVector::from_column_slice(&qd);
            assert_close(&jdqd.as_slice()[3..], p_dd.as_slice(), 1e-5, "J' q' vs p''");
            assert_close(
                &[bias.ang.as_slice(), bias.lin.as_slice()].concat(),
                jdqd.as_slice(),
                1e-12,
                "bias of J'",
            );
            let spatial = rbd::point_bias_acceleration(&model, &mut ws, &q, &qd, body, &point);
            assert_close(
                &[spatial.ang.as_slice(), spatial.lin.as_slice()].concat(),
                jdqd.as_slice(),
                1e-11,
                &format!("{} spatial pass vs J' q'", model.name),
            );
        }
    }
}

#[test]
fn bias_acceleration_of_a_spinning_link_is_centripetal() {
    // One revolute joint about z, a point at radius r: p'' = -w^2 r (inwards), omega' = 0.
    let mut model = rbd::sample::random_chain(5, 1);
    model.joints[0].kind = rbd::JointKind::Revolute;
    model.joints[0].axis = Vector3::z();
    model.joints[0].placement = nalgebra::Isometry3::identity();
    let mut ws = Workspace::new(&model);
    let (r, w) = (0.7, 3.0);
    let a = rbd::point_bias_acceleration(&model, &mut ws, &[0.0], &[w], 0, &Vector3::new(r, 0.0, 0.0));
    assert_close(a.lin.as_slice(), &[-w * w * r, 0.0, 0.0], 1e-12, "centripetal");
    assert_close(a.ang.as_slice(), &[0.0; 3], 1e-15, "no angular bias");
}
