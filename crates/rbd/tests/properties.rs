//! Physical properties of the algorithms on random URDF-like chains (random axes, principal or
//! not; random placements; random physically consistent inertias; revolute and prismatic joints
//! mixed), n = 1..=MAX_DOF. Each property is checked against something computed another way:
//! finite differences of M or of the energies, the other algorithm, a simulation.

mod common;

use common::*;
use nalgebra::{DMatrix, DVector, Vector3};
use rbd::sample::Rng;
use rbd::{Jacobian, Workspace};

const STATES: usize = 4;

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_gives_rnea_columns() {
    for model in chains(4) {
        let n = model.dof();
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(1);
        for _ in 0..STATES {
            let q = vector(&mut rng, n, 3.0);
            let m = mass_matrix(&model, &mut ws, &q);
            assert_close_m(&m, &m.transpose(), 1e-14, &model.name);
            let eig = m.clone().symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "{}: eigenvalues {eig}", model.name);
            // M e_j = RNEA(q, 0, e_j) - g(q): CRBA against RNEA.
            let g = gravity(&model, &mut ws, &q);
            for j in 0..n {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                let col = rnea(&model, &mut ws, &q, &vec![0.0; n], &e) - &g;
                assert_close(
                    col.as_slice(),
                    m.column(j).as_slice(),
                    1e-12,
                    &format!("{} M col {j}", model.name),
                );
            }
        }
    }
}

/// ∂M/∂q_l by central differences.
fn dm_dq(model: &rbd::SerialModel, ws: &mut Workspace, q: &[f64], l: usize, h: f64) -> DMatrix<f64> {
    let mut e = vec![0.0; q.len()];
    e[l] = 1.0;
    (mass_matrix(model, ws, &step(q, &e, h)) - mass_matrix(model, ws, &step(q, &e, -h))) / (2.0 * h)
}

#[test]
fn coriolis_matrix_is_the_christoffel_matrix_and_m_dot_minus_2c_is_skew() {
    let h = 1e-6;
    for model in chains(3) {
        let n = model.dof();
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(2);
        for _ in 0..STATES {
            let q = vector(&mut rng, n, 3.0);
            let qd = vector(&mut rng, n, 2.0);
            let c = coriolis(&model, &mut ws, &q, &qd);
            // C_kj = Σ_l ½ (∂_l M_kj + ∂_j M_kl - ∂_k M_jl) q'_l, from finite differences of CRBA.
            let dm: Vec<DMatrix<f64>> = (0..n).map(|l| dm_dq(&model, &mut ws, &q, l, h)).collect();
            let christoffel = DMatrix::from_fn(n, n, |k, j| {
                (0..n)
                    .map(|l| 0.5 * (dm[l][(k, j)] + dm[j][(k, l)] - dm[k][(j, l)]) * qd[l])
                    .sum::<f64>()
            });
            assert_close_m(&c, &christoffel, 1e-7, &format!("{} C", model.name));
            // M' along the motion, and x ᵀ (M' - 2C) x = 0 for any x.
            let m_dot = (mass_matrix(&model, &mut ws, &step(&q, &qd, h))
                - mass_matrix(&model, &mut ws, &step(&q, &qd, -h)))
                / (2.0 * h);
            assert_close_m(
                &(&c + c.transpose()),
                &m_dot,
                1e-7,
                &format!("{} M' = C + Cᵀ", model.name),
            );
            let x = DVector::from_vec(vector(&mut rng, n, 1.0));
            let skew = (x.transpose() * (&m_dot - 2.0 * &c) * &x)[(0, 0)];
            let scale = x.norm_squared() * (m_dot.norm() + c.norm());
            assert!(
                skew.abs() <= 1e-8 * (1.0 + scale),
                "{}: xᵀ(M' - 2C)x = {skew}",
                model.name
            );
        }
    }
}

#[test]
fn rnea_is_m_qdd_plus_c_qd_plus_g_and_two_velocity_is_m_zeta_plus_c_xi_plus_g() {
    for model in chains(4) {
        let n = model.dof();
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(3);
        for _ in 0..STATES {
            let [q, qd, qdd, xi, zeta] = [3.0, 2.0, 2.0, 2.0, 2.0].map(|w| vector(&mut rng, n, w));
            let m = mass_matrix(&model, &mut ws, &q);
            let c = coriolis(&model, &mut ws, &q, &qd);
            let g = gravity(&model, &mut ws, &q);
            let v = |x: &[f64]| DVector::from_column_slice(x);
            let tau = rnea(&model, &mut ws, &q, &qd, &qdd);
            let expect = &m * v(&qdd) + &c * v(&qd) + &g;
            assert_close(
                tau.as_slice(),
                expect.as_slice(),
                1e-12,
                &format!("{} rnea", model.name),
            );
            let mut sl = vec![0.0; n];
            rbd::rnea_two_velocity(&model, &mut ws, &q, &qd, &xi, &zeta, &mut sl);
            let expect = &m * v(&zeta) + &c * v(&xi) + &g;
            assert_close(&sl, expect.as_slice(), 1e-12, &format!("{} slotine-li", model.name));
            // With xi = q' it is RNEA; the velocity arguments of C commute: C(q, x) y = C(q, y) x.
            rbd::rnea_two_velocity(&model, &mut ws, &q, &qd, &qd, &qdd, &mut sl);
            assert_close(
                &sl,
                tau.as_slice(),
                1e-12,
                &format!("{} slotine-li(xi = qd)", model.name),
            );
            let cx = coriolis(&model, &mut ws, &q, &xi) * v(&qd);
            assert_close(
                (&c * v(&xi)).as_slice(),
                cx.as_slice(),
                1e-12,
                &format!("{} C symmetry", model.name),
            );
        }
    }
}

#[test]
fn aba_inverts_rnea_and_agrees_with_crba_cholesky() {
    for model in chains(4) {
        let n = model.dof();
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(4);
        for _ in 0..STATES {
            let [q, qd, qdd] = [3.0, 2.0, 2.0].map(|w| vector(&mut rng, n, w));
            let tau = rnea(&model, &mut ws, &q, &qd, &qdd);
            let back = aba(&model, &mut ws, &q, &qd, tau.as_slice());
            // Relative to M's conditioning: ABA divides by articulated inertias.
            let m = mass_matrix(&model, &mut ws, &q);
            let eig = m.symmetric_eigenvalues();
            let cond = eig.max() / eig.min();
            assert_close(
                back.as_slice(),
                &qdd,
                1e-14 * cond.max(100.0),
                &format!("{} aba(rnea)", model.name),
            );
            let mut chol = vec![0.0; n];
            rbd::forward_dynamics_cholesky(&model, &mut ws, &q, &qd, tau.as_slice(), &mut chol).unwrap();
            assert_close(
                &chol,
                &qdd,
                1e-14 * cond.max(100.0),
                &format!("{} crba+cholesky", model.name),
            );
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_potential_energy() {
    let h = 1e-6;
    for model in chains(4) {
        let n = model.dof();
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(5);
        for _ in 0..STATES {
            let q = vector(&mut rng, n, 3.0);
            let g = gravity(&model, &mut ws, &q);
            let du: Vec<f64> = (0..n)
                .map(|j| {
                    let mut e = vec![0.0; n];
                    e[j] = 1.0;
                    let up = rbd::potential_energy(&model, &mut ws, &step(&q, &e, h));
                    let down = rbd::potential_energy(&model, &mut ws, &step(&q, &e, -h));
                    (up - down) / (2.0 * h)
                })
                .collect();
            assert_close(g.as_slice(), &du, 1e-7, &format!("{} g = dU/dq", model.name));
        }
    }
}

#[test]
fn kinetic_energy_is_half_qd_m_qd() {
    for model in chains(3) {
        let n = model.dof();
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(6);
        let [q, qd] = [3.0, 2.0].map(|w| vector(&mut rng, n, w));
        let m = mass_matrix(&model, &mut ws, &q);
        let v = DVector::from_vec(qd.clone());
        let t = 0.5 * (v.transpose() * m * &v)[(0, 0)];
        let k = rbd::kinetic_energy(&model, &mut ws, &q, &qd);
        assert_close(&[k], &[t], 1e-13, &model.name);
        assert!(k > 0.0);
    }
}

/// RK4 on ABA with tau = 0: x' = (q', aba(q, q', 0)). Fixed-size arrays: this runs thousands
/// of steps in a debug build.
fn rk4(model: &rbd::SerialModel, ws: &mut Workspace, q: &mut [f64], qd: &mut [f64], dt: f64) {
    const N: usize = rbd::MAX_DOF;
    let n = q.len();
    let zero = [0.0; N];
    let mut acc = |q: &[f64; N], qd: &[f64; N]| {
        let mut a = [0.0; N];
        rbd::aba(model, ws, &q[..n], &qd[..n], &zero[..n], &mut a[..n]);
        a
    };
    let at = |x: &[f64], k: &[f64; N], h: f64| {
        let mut y = [0.0; N];
        for i in 0..n {
            y[i] = x[i] + h * k[i];
        }
        y
    };
    let (mut q0, mut v0) = ([0.0; N], [0.0; N]);
    q0[..n].copy_from_slice(q);
    v0[..n].copy_from_slice(qd);
    let k1v = v0;
    let k1a = acc(&q0, &v0);
    let k2v = at(qd, &k1a, dt / 2.0);
    let k2a = acc(&at(q, &k1v, dt / 2.0), &k2v);
    let k3v = at(qd, &k2a, dt / 2.0);
    let k3a = acc(&at(q, &k2v, dt / 2.0), &k3v);
    let k4v = at(qd, &k3a, dt);
    let k4a = acc(&at(q, &k3v, dt), &k4v);
    for i in 0..n {
        q[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        qd[i] += dt / 6.0 * (k1a[i] + 2.0 * k2a[i] + 2.0 * k3a[i] + k4a[i]);
    }
}

#[test]
fn energy_is_conserved_in_free_motion() {
    // Without gravity T is conserved; with it T + U. RK4's error is O(dt^4), so halving dt
    // must shrink the drift about 16x (it does, 14-17x, on these chains over 1 s at
    // dt = 10 ms and 5 ms): the drift is the integrator's, not an error in the dynamics,
    // which would not shrink with dt.
    for with_gravity in [false, true] {
        for mut model in chains(1) {
            if !with_gravity {
                model.gravity = Vector3::zeros();
            }
            let n = model.dof();
            let mut ws = Workspace::new(&model);
            let mut rng = Rng::new(7);
            let [q0, qd0] = [3.0, 2.0].map(|w| vector(&mut rng, n, w));
            let energy = |ws: &mut Workspace, q: &[f64], qd: &[f64]| {
                rbd::kinetic_energy(&model, ws, q, qd) + rbd::potential_energy(&model, ws, q)
            };
            let e0 = energy(&mut ws, &q0, &qd0);
            let t0 = rbd::kinetic_energy(&model, &mut ws, &q0, &qd0);
            let drift = |ws: &mut Workspace, dt: f64| {
                let (mut q, mut qd) = (q0.clone(), qd0.clone());
                let steps = (1.0 / dt).round() as usize;
                let mut worst: f64 = 0.0;
                for k in 1..=steps {
                    rk4(&model, ws, &mut q, &mut qd, dt);
                    if k % 2 == 0 {
                        worst = worst.max((energy(ws, &q, &qd) - e0).abs());
                    }
                }
                worst
            };
            let coarse = drift(&mut ws, 1e-2);
            let fine = drift(&mut ws, 5e-3);
            let what = format!("{} (gravity {with_gravity})", model.name);
            assert!(
                coarse <= 1e-6 * (t0 + e0.abs()),
                "{what}: energy drift {coarse:e} of {e0}"
            );
            assert!(
                fine <= coarse / 8.0 || fine < 1e-12 * (t0 + e0.abs()),
                "{what}: drift {coarse:e} -> {fine:e}"
            );
        }
    }
}

#[test]
fn jacobian_is_the_derivative_of_forward_kinematics() {
    let h = 1e-6;
    for model in chains(3) {
        let n = model.dof();
        let mut ws = Workspace::new(&model);
        let mut rng = Rng::new(8);
        for _ in 0..STATES {
            let [q, qd] = [3.0, 2.0].map(|w| vector(&mut rng, n, w));
            let body = (rng.next_u64() % n as u64) as usize;
            let point = rng.vector(0.5);
            let mut jac = Jacobian::zeros();
            rbd::jacobian(&model, &mut ws, &q, body, &point, &mut jac);
            let pose = |ws: &mut Workspace, q: &[f64]| {
                rbd::forward_kinematics(&model, ws, q);
                let o = *ws.body_pose(body);
                (o.rot, o.act_point(&point))
            };
            for j in 0..n {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                let (r_up, p_up) = pose(&mut ws, &step(&q, &e, h));
                let (r_dn, p_dn) = pose(&mut ws, &step(&q, &e, -h));
                let (r, _) = pose(&mut ws, &q);
                // [ω]× = R' Rᵀ.
                let w = (r_up - r_dn) / (2.0 * h) * r.transpose();
                let ang = Vector3::new(w[(2, 1)] - w[(1, 2)], w[(0, 2)] - w[(2, 0)], w[(1, 0)] - w[(0, 1)]) / 2.0;
                let lin = (p_up - p_dn) / (2.0 * h);
                let col: Vec<f64> = jac.column(j).iter().copied().collect();
                let fd = [ang.x, ang.y, ang.z, lin.x, lin.y, lin.z];
                assert_close(&col, &fd, 1e-8, &format!("{} J body {body} col {j}", model.name));
            }
            // J q' is the velocity RNEA propagates (body frame, at the frame's origin), moved to
            // the point and rotated into the base frame.
            rbd::rnea(&model, &mut ws, &q, &qd, &vec![0.0; n], &mut vec![0.0; n]);
            let v = *ws.body_velocity(body);
            let (r, _) = pose(&mut ws, &q);
            let expect_w = r * v.ang;
            let expect_p = r * (v.lin + v.ang.cross(&point));
            let jv = jac.columns(0, n) * DVector::from_column_slice(&qd);
            let expect = [expect_w.x, expect_w.y, expect_w.z, expect_p.x, expect_p.y, expect_p.z];
            assert_close(jv.as_slice(), &expect, 1e-12, &format!("{} J q'", model.name));
        }
    }
}

#[test]
fn friction_is_viscous_plus_coulomb_and_zero_at_rest() {
    let model = rbd::sample::random_chain(9, 3);
    let mut f = [0.0; 3];
    rbd::friction(&model, &[1.5, 0.0, -2.0], &mut f);
    let j = &model.joints;
    assert_close(
        &f,
        &[
            j[0].viscous * 1.5 + j[0].coulomb,
            0.0,
            -2.0 * j[2].viscous - j[2].coulomb,
        ],
        1e-15,
        "friction",
    );
    assert!(f[0] > 0.0 && f[2] < 0.0, "friction opposes motion: {f:?}");
}
