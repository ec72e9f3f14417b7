//! `armctl dynamics ROBOT.urdf --q ...`: the model terms at one state, the quick check users
//! make with Pinocchio: M(q), C(q, q'), g(q), RNEA tau = M q'' + C q' + g (+ friction), ABA run
//! back on that tau, the regressor Y(q, q', q'') (Y theta = the rigid-body tau) and the number
//! of base parameters.

use rbd::{JointMatrix, SerialModel, Workspace};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use transport::process::{EXIT_CONFIG, EXIT_OK};

// rbd sizes its workspaces for the wire's joint count.
const _: () = assert!(rbd::MAX_DOF == msgs::MAX_DOF);

#[derive(Debug, clap::Args)]
pub struct DynamicsArgs {
    /// The robot's URDF file.
    pub urdf: PathBuf,
    /// Joint positions, one per actuated joint (rad or m), comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
    pub q: Vec<f64>,
    /// Joint velocities [default: 0].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub qd: Option<Vec<f64>>,
    /// Joint accelerations [default: 0].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub qdd: Option<Vec<f64>>,
    /// The actuated chain, comma-separated joint names [default: every movable joint, which must
    /// form one chain]; the other movable joints are locked at 0.
    #[arg(long, value_delimiter = ',')]
    pub joints: Option<Vec<String>>,
    /// Accept link inertias that violate the triangle inequality (published sets such as the
    /// PUMA 560's do); each is reported.
    #[arg(long)]
    pub allow_triangle_violation: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The terms at one state.
struct Terms {
    /// Y(q, q', q'') over the ten parameters per body, n x 10 n.
    y: Vec<Vec<f64>>,
    /// Base parameters: their number, and the regrouped expressions.
    base_rank: usize,
    base: Vec<String>,
    m: JointMatrix,
    c: JointMatrix,
    g: Vec<f64>,
    friction: Vec<f64>,
    rnea: Vec<f64>,
    aba_qdd: Vec<f64>,
}

fn terms(model: &SerialModel, q: &[f64], qd: &[f64], qdd: &[f64]) -> Terms {
    let n = model.dof();
    let mut ws = Workspace::new(model);
    let (mut m, mut c) = (JointMatrix::zeros(), JointMatrix::zeros());
    rbd::crba(model, &mut ws, q, &mut m);
    rbd::coriolis_matrix(model, &mut ws, q, qd, &mut c);
    let (mut g, mut friction, mut rnea, mut aba_qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    rbd::gravity(model, &mut ws, q, &mut g);
    rbd::friction(model, qd, &mut friction);
    rbd::rnea(model, &mut ws, q, qd, qdd, &mut rnea);
    // ABA on the rigid-body tau must give q'' back; then the friction, for what the arm needs.
    rbd::aba(model, &mut ws, q, qd, &rnea, &mut aba_qdd);
    for (r, f) in rnea.iter_mut().zip(&friction) {
        *r += f;
    }
    let mut reg = rbd::Regressor::new(model, rbd::FrictionColumns::None);
    rbd::regressor(model, &mut ws, q, qd, qd, qdd, &mut reg);
    let p = reg.columns();
    let y = (0..n).map(|i| (0..p).map(|j| reg.y[(i, j)]).collect()).collect();
    let bp = rbd::base_parameters(model, rbd::FrictionColumns::None, rbd::BaseOptions::default());
    let base = bp.expressions(&model.param_names(rbd::FrictionColumns::None));
    Terms {
        y,
        base_rank: bp.rank,
        base,
        m,
        c,
        g,
        friction,
        rnea,
        aba_qdd,
    }
}

fn rows(m: &JointMatrix, n: usize) -> Vec<Vec<f64>> {
    (0..n).map(|i| (0..n).map(|j| m[(i, j)]).collect()).collect()
}

fn vector(name: &str, v: &[f64], want: usize) -> Result<Vec<f64>, String> {
    if v.len() != want {
        return Err(format!("--{name}: {} values given for {want} actuated joints", v.len()));
    }
    if let Some((j, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(format!("--{name}: value {} of joint {} is not finite", x, j + 1));
    }
    Ok(v.to_vec())
}

pub fn run(a: DynamicsArgs) -> ExitCode {
    let opts = urdf_model::LoadOptions {
        joints: a.joints.clone(),
        allow_triangle_violation: a.allow_triangle_violation,
        ..Default::default()
    };
    let arm = match urdf_model::load_arm(&a.urdf, &opts) {
        Ok(arm) => arm,
        Err(e) => {
            eprintln!("armctl: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    let model = &arm.model;
    let n = model.dof();
    let zeros = vec![0.0; n];
    let inputs = (|| {
        Ok::<_, String>((
            vector("q", &a.q, n)?,
            vector("qd", a.qd.as_deref().unwrap_or(&zeros), n)?,
            vector("qdd", a.qdd.as_deref().unwrap_or(&zeros), n)?,
        ))
    })();
    let (q, qd, qdd) = match inputs {
        Ok(v) => v,
        Err(e) => {
            eprintln!("armctl: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    for w in &arm.warnings {
        eprintln!("armctl: warning: {w}");
    }
    let t = terms(model, &q, &qd, &qdd);
    let names: Vec<&str> = model.joints.iter().map(|j| j.name.as_str()).collect();
    if a.json {
        let v = json!({
            "robot": model.name,
            "urdf": a.urdf.display().to_string(),
            "joints": names,
            "locked": arm.locked,
            "q": q, "qd": qd, "qdd": qdd,
            "M": rows(&t.m, n),
            "C": rows(&t.c, n),
            "g": t.g,
            "friction": t.friction,
            "rnea": t.rnea,
            "aba_qdd": t.aba_qdd,
            "pi": model.pi(),
            "param_names": model.param_names(rbd::FrictionColumns::None),
            "regressor_Y": t.y,
            "base_parameter_rank": t.base_rank,
            "base_parameters": t.base,
        });
        println!("{}", serde_json::to_string_pretty(&v).expect("JSON of numbers"));
    } else {
        print!("{}", render(model, &names, &arm.locked, &q, &qd, &qdd, &t));
    }
    ExitCode::from(EXIT_OK)
}

#[allow(clippy::too_many_arguments)]
fn render(
    model: &SerialModel,
    names: &[&str],
    locked: &[(String, f64)],
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    t: &Terms,
) -> String {
    use std::fmt::Write as _;
    let n = model.dof();
    let mut o = String::new();
    let v = |x: &[f64]| x.iter().map(|x| format!("{x:>12.6}")).collect::<Vec<_>>().join(" ");
    let _ = writeln!(o, "{}: {n} actuated joints ({})", model.name, names.join(", "));
    if !locked.is_empty() {
        let l: Vec<String> = locked.iter().map(|(j, p)| format!("{j} = {p}")).collect();
        let _ = writeln!(o, "locked: {}", l.join(", "));
    }
    let _ = writeln!(o, "q     {}", v(q));
    let _ = writeln!(o, "q'    {}", v(qd));
    let _ = writeln!(o, "q''   {}", v(qdd));
    for (label, m) in [("M(q)", &t.m), ("C(q, q')", &t.c)] {
        let _ = writeln!(o, "{label}:");
        for r in rows(m, n) {
            let _ = writeln!(o, "      {}", v(&r));
        }
    }
    let _ = writeln!(o, "g(q)  {}", v(&t.g));
    let _ = writeln!(o, "F(q') {}", v(&t.friction));
    let _ = writeln!(o, "tau = M q'' + C q' + g + F (RNEA):");
    let _ = writeln!(o, "      {}", v(&t.rnea));
    let _ = writeln!(o, "ABA on the rigid-body tau gives q'' = {}", v(&t.aba_qdd));
    let _ = writeln!(
        o,
        "regressor Y(q, q', q''): {n} x {} (10 per body; --json prints it), Y theta = the rigid-body tau",
        t.y.first().map_or(0, Vec::len)
    );
    let _ = writeln!(o, "base parameters: {} of {}", t.base_rank, rbd::BODY_PARAMS * n);
    for b in &t.base {
        let _ = writeln!(o, "      {b}");
    }
    o
}
