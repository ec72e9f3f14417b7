//! The wire carries every parameter a serial arm of `MAX_DOF` joints has: a Franka Panda from its
//! URDF, adapting its 10 inertial parameters per body and viscous and Coulomb friction per joint,
//! publishes all 84 estimates in one `ControllerStatus`, and a monitor reads them back.

mod common;
use common::*;
use msgs::{names, pack, ControllerStatus, MAX_DOF, MAX_PARAMS};
use rbd::FrictionColumns;
use transport::ipc::Endpoint;

// The regressor's column count is what the wire must carry.
const _: () = assert!(rbd::MAX_PARAMS == MAX_PARAMS && rbd::MAX_DOF == MAX_DOF);

fn panda() -> rbd::SerialModel {
    let opts = urdf_model::LoadOptions {
        joints: Some((1..=7).map(|j| format!("panda_joint{j}")).collect()),
        ..Default::default()
    };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/panda.urdf");
    urdf_model::load(&path, &opts).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn all_84_parameters_of_a_panda_travel_in_one_controller_status() {
    let arm = panda();
    let friction = FrictionColumns::ViscousCoulomb;
    let names_ = arm.param_names(friction);
    assert_eq!((arm.dof(), names_.len()), (7, MAX_PARAMS), "{names_:?}");
    assert_eq!(names_[MAX_PARAMS - 1], "panda_joint7.fc");
    // Distinct, non-zero values in every slot (the URDF's inertias, friction set apart), so a
    // lost, shifted or truncated entry shows.
    let theta: Vec<f64> = arm
        .theta(friction)
        .iter()
        .enumerate()
        .map(|(k, v)| v + 1e3 * (k + 1) as f64)
        .collect();
    let sent = ControllerStatus {
        seq: 7,
        dof: 7,
        n_estimates: MAX_PARAMS as u32,
        theta_hat: pack(&theta),
        q_err: pack(&[-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0]),
        tau: pack(&[9.0; MAX_DOF]),
        ..Default::default()
    };

    let inst = instance("wire-params");
    let reader = Endpoint::new(&inst, "monitor").unwrap();
    let status = reader.subscriber::<ControllerStatus>(names::CONTROLLER_STATUS).unwrap();
    let writer = Endpoint::new(&inst, "controller").unwrap();
    // Kept alive until read: a sample lives in its publisher's shared memory.
    let publisher = writer.publisher::<ControllerStatus>(names::CONTROLLER_STATUS).unwrap();
    publisher.send_and_notify(sent).unwrap();
    let mut got = None;
    assert!(
        wait_until(within(10.0), || {
            got = status.latest().unwrap();
            got.is_some()
        }),
        "no ControllerStatus arrived"
    );
    let got = got.unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&got.theta_hat), bits(&theta));
    assert_eq!((got.q_err, got.tau), (sent.q_err, sent.tau));

    // The monitor's live line shows the first estimates and accounts for the rest by count
    // and by the norm of all of them (the last Coulomb friction included).
    let line = monitor::render(&inst, &got, None, None);
    let first: Vec<String> = theta[..monitor::SHOWN_ESTIMATES]
        .iter()
        .map(|v| format!("{v:.4}"))
        .collect();
    assert!(line.contains(&format!("theta^=[{}", first.join(", "))), "{line}");
    let norm = theta.iter().map(|v| v * v).sum::<f64>().sqrt();
    let rest = format!("... {} more; norm {norm:.4}]", MAX_PARAMS - monitor::SHOWN_ESTIMATES);
    assert!(line.contains(&rest), "{rest:?} not in {line}");
    drop((status, publisher, reader, writer));
    assert_no_leftovers(&inst);
}
