//! Physical consistency of the bodies: the shipped arms' parameters (and the known defects of
//! the published PUMA 560 table), and each condition failing on its own in a mutated body.

mod common;
#[path = "common/facts.rs"]
mod facts;
#[path = "common/puma.rs"]
mod puma;

use common::*;
use nalgebra::{Matrix3, Vector3};
use rbd::{check_bodies, check_body, FrictionColumns, Inconsistency, Inertial, SerialModel, BODY_PARAMS};

fn arms() -> Vec<(SerialModel, serde_json::Value)> {
    let data = puma::vectors();
    let arms = &data["arms"];
    vec![
        (puma::puma(&arms["puma560"]), arms["puma560"].clone()),
        (facts::from_urdf_facts("panda", &arms["panda"]), arms["panda"].clone()),
        (facts::from_urdf_facts("ur5", &arms["ur5"]), arms["ur5"].clone()),
    ]
}

#[test]
fn shipped_and_random_bodies_are_physically_consistent() {
    let [puma, panda, ur5]: [SerialModel; 3] = arms()
        .into_iter()
        .map(|(m, _)| m)
        .collect::<Vec<_>>()
        .try_into()
        .unwrap();
    for model in [&panda, &ur5] {
        model.check_physical().unwrap_or_else(|e| panic!("{}: {e}", model.name));
    }
    // The PUMA 560's table (Armstrong, Khatib & Burdick 1986, as the Robotics Toolbox ships it)
    // is not all bodies: link 1 has no mass, only the moment about joint 1's axis that matters,
    // and link 3's principal moments (0.0125, 0.066, 0.086) break the triangle inequality.
    let theta = puma.theta(FrictionColumns::None);
    let defects: Vec<Option<Inconsistency>> = theta
        .chunks_exact(BODY_PARAMS)
        .map(|pi| check_body(pi.try_into().unwrap()).err())
        .collect();
    assert_eq!(defects[0], Some(Inconsistency::MassNotPositive { mass: 0.0 }));
    let Some(Inconsistency::TriangleInequality { principal }) = defects[2] else {
        panic!("PUMA link 3: {:?}", defects[2]);
    };
    assert_close(
        &principal,
        &[0.0125, 0.066, 0.086],
        1e-12,
        "PUMA link 3 principal moments",
    );
    assert!(
        defects[1].is_none() && defects[3..].iter().all(Option::is_none),
        "{defects:?}"
    );
    assert_eq!(puma.check_physical().unwrap_err().body, 0);
    for model in chains(2) {
        let theta = model.theta(FrictionColumns::ViscousCoulomb);
        check_bodies(&theta, model.dof()).unwrap_or_else(|e| panic!("{}: {e}", model.name));
    }
    // A body without mass (a URDF link without <inertial>) is no body, not a wrong one.
    assert_eq!(check_body(&[0.0; BODY_PARAMS]), Ok(()));
    // A flat body (I_3 = I_1 + I_2) is on the boundary and consistent.
    let plate = Inertial::from_com(
        2.0,
        Vector3::new(0.1, 0.0, 0.0),
        Matrix3::from_diagonal(&[1.0, 2.0, 3.0].into()),
    );
    assert_eq!(check_body(&plate.pi), Ok(()));
}

/// Each condition fails on its own in a mutated body of the Panda, and is reported for that
/// body: a negative mass (centre of mass at the origin, inertia fine), a principal moment below
/// zero (diag(-0.01, I, I): the triangle inequality holds, semi-definiteness does not),
/// principal moments (1, 1, 3) (positive definite, not a triangle), a NaN.
#[test]
fn each_consistency_condition_fails_alone() {
    let (panda, _) = arms().remove(1);
    let theta = panda.theta(FrictionColumns::Viscous);
    let r = nalgebra::Rotation3::from_euler_angles(0.4, -0.9, 1.7).into_inner();
    let rotated = |d: [f64; 3]| r * Matrix3::from_diagonal(&d.into()) * r.transpose();
    let c = Vector3::new(0.05, -0.1, 0.2);
    let mut negative = [0.0; BODY_PARAMS];
    negative[0] = -0.5;
    negative[4] = 0.1;
    negative[6] = 0.1;
    negative[9] = 0.1;
    type Expect = fn(&Inconsistency) -> bool;
    let cases: [([f64; BODY_PARAMS], Expect); 4] = [
        (
            negative,
            |d| matches!(d, Inconsistency::MassNotPositive { mass } if *mass == -0.5),
        ),
        (
            Inertial::from_com(1.5, c, rotated([-0.01, 0.2, 0.2])).pi,
            |d| matches!(d, Inconsistency::InertiaNotPositiveSemiDefinite { principal } if (principal[0] + 0.01).abs() < 1e-12),
        ),
        (
            Inertial::from_com(1.5, c, rotated([1.0, 1.0, 3.0])).pi,
            |d| matches!(d, Inconsistency::TriangleInequality { principal } if (principal[2] - 3.0).abs() < 1e-12),
        ),
        ([f64::NAN; BODY_PARAMS], |d| *d == Inconsistency::NotFinite),
    ];
    for (k, (pi, expected)) in cases.iter().enumerate() {
        for body in [0, 3, 6] {
            let mut t = theta.clone();
            t[BODY_PARAMS * body..BODY_PARAMS * (body + 1)].copy_from_slice(pi);
            let e = check_bodies(&t, 7).expect_err("mutated");
            assert_eq!(e.body, body, "case {k}");
            assert!(expected(&e.defect), "case {k}: {e}");
            let mut m = panda.clone();
            m.set_theta(&t, FrictionColumns::Viscous);
            assert_eq!(m.check_physical(), Err(e));
        }
    }
    // On or just inside each boundary is consistent: an ideal rod, moments (1, 1, 1.999).
    for d in [[0.0, 0.2, 0.2], [1.0, 1.0, 1.999]] {
        assert_eq!(check_body(&Inertial::from_com(1.5, c, rotated(d)).pi), Ok(()), "{d:?}");
    }
}
