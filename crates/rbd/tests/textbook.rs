//! Closed-form textbook dynamics, independent of any other algorithm: the planar two-link arm
//! (Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*, §7.4, whose C is the
//! Christoffel one) and a mass on a vertical prismatic joint carried by a turntable.

mod common;

use common::*;
use nalgebra::{DMatrix, Isometry3, Matrix3, Vector3};
use rbd::{Inertial, Joint, JointKind, Limits, SerialModel, Workspace};

fn joint(kind: JointKind, axis: Vector3<f64>, at: Vector3<f64>, inertial: Inertial) -> Joint {
    Joint {
        name: "j".into(),
        kind,
        axis,
        placement: Isometry3::translation(at.x, at.y, at.z),
        limits: Limits::default(),
        viscous: 0.0,
        coulomb: 0.0,
        body_name: "b".into(),
        inertial,
    }
}

#[test]
fn planar_two_link_arm_matches_its_closed_form() {
    let (m1, m2, l1, lc1, lc2, i1, i2, g0) = (1.3, 0.8, 0.6, 0.25, 0.3, 0.04, 0.02, 9.81);
    let body = |m, lc, i| {
        Inertial::from_com(
            m,
            Vector3::new(lc, 0.0, 0.0),
            Matrix3::from_diagonal(&Vector3::new(0.01, i, i)),
        )
    };
    let model = SerialModel {
        name: "planar 2R".into(),
        joints: vec![
            joint(JointKind::Revolute, Vector3::z(), Vector3::zeros(), body(m1, lc1, i1)),
            joint(
                JointKind::Revolute,
                Vector3::z(),
                Vector3::new(l1, 0.0, 0.0),
                body(m2, lc2, i2),
            ),
        ],
        gravity: Vector3::new(0.0, -g0, 0.0),
    };
    let mut ws = Workspace::new(&model);
    let states: [([f64; 2], [f64; 2]); 3] = [
        ([0.4, -1.2], [0.7, 1.9]),
        ([2.5, 0.3], [-1.1, 0.4]),
        ([-0.9, 2.8], [0.0, -2.2]),
    ];
    for (q, qd) in states {
        let (c2, s2) = (q[1].cos(), q[1].sin());
        let m = DMatrix::from_row_slice(
            2,
            2,
            &[
                m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i1 + i2,
                m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2,
                m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2,
                m2 * lc2 * lc2 + i2,
            ],
        );
        let h = -m2 * l1 * lc2 * s2;
        let c = DMatrix::from_row_slice(2, 2, &[h * qd[1], h * (qd[0] + qd[1]), -h * qd[0], 0.0]);
        let c12 = (q[0] + q[1]).cos();
        let g = [
            (m1 * lc1 + m2 * l1) * g0 * q[0].cos() + m2 * lc2 * g0 * c12,
            m2 * lc2 * g0 * c12,
        ];
        assert_close_m(&mass_matrix(&model, &mut ws, &q), &m, 1e-14, "M");
        assert_close_m(&coriolis(&model, &mut ws, &q, &qd), &c, 1e-14, "C");
        assert_close(gravity(&model, &mut ws, &q).as_slice(), &g, 1e-14, "g");
    }
}

#[test]
fn turntable_with_a_vertical_slider_matches_its_closed_form() {
    // Joint 1 turns about z; joint 2 lifts a point-like mass m at radius r along z. M =
    // diag(I + m r², m), no velocity coupling, g = (0, m g0).
    let (i_table, m, r, g0) = (0.5, 2.0, 0.3, 9.81);
    let table = Inertial::from_com(
        1.0,
        Vector3::zeros(),
        Matrix3::from_diagonal(&Vector3::new(0.2, 0.2, i_table)),
    );
    let mass = Inertial::from_com(m, Vector3::zeros(), Matrix3::zeros());
    let model = SerialModel {
        name: "turntable".into(),
        joints: vec![
            joint(JointKind::Revolute, Vector3::z(), Vector3::zeros(), table),
            joint(JointKind::Prismatic, Vector3::z(), Vector3::new(r, 0.0, 0.0), mass),
        ],
        gravity: Vector3::new(0.0, 0.0, -g0),
    };
    let mut ws = Workspace::new(&model);
    let (q, qd) = ([1.1, 0.4], [2.0, -0.7]);
    let expect = DMatrix::from_row_slice(2, 2, &[i_table + m * r * r, 0.0, 0.0, m]);
    assert_close_m(&mass_matrix(&model, &mut ws, &q), &expect, 1e-14, "M");
    assert_close_m(&coriolis(&model, &mut ws, &q, &qd), &DMatrix::zeros(2, 2), 1e-14, "C");
    assert_close(gravity(&model, &mut ws, &q).as_slice(), &[0.0, m * g0], 1e-14, "g");
    // Spinning pushes nothing along z; the mass's centripetal force is the table's business.
    assert_close(
        rnea(&model, &mut ws, &q, &qd, &[0.0, 0.0]).as_slice(),
        &[0.0, m * g0],
        1e-14,
        "rnea",
    );
}
