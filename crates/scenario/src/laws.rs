//! Which keys each control law takes in `[controller]`: one table, so that a given key a law
//! does not use is an error (never silently ignored) and a missing required one is named.

use arm_core::law::LawId;

/// How many values a key holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dim {
    /// One per joint (or one number for all).
    Joint,
    /// One per model parameter (or one number for all).
    Param,
    /// One number.
    Scalar,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sign {
    Positive,
    NonNegative,
}

#[derive(Debug, Clone, Copy)]
pub struct Key {
    pub name: &'static str,
    pub dim: Dim,
    pub sign: Sign,
    /// `None`: required.
    pub default: Option<f64>,
    pub doc: &'static str,
}

const fn req(name: &'static str, dim: Dim, doc: &'static str) -> Key {
    Key {
        name,
        dim,
        sign: Sign::Positive,
        default: None,
        doc,
    }
}
const fn opt(name: &'static str, dim: Dim, sign: Sign, default: f64, doc: &'static str) -> Key {
    Key {
        name,
        dim,
        sign,
        default: Some(default),
        doc,
    }
}

const KP: Key = req("kp", Dim::Joint, "position gain K_p");
const KD: Key = req("kd", Dim::Joint, "velocity / s gain K_d (K_D)");
const KV: Key = req("kv", Dim::Joint, "gain K_v on s");
const LAMBDA: Key = req("lambda", Dim::Joint, "sliding-surface slope Lambda");
const GAMMA: Key = req("gamma", Dim::Param, "adaptation gain Gamma (diagonal)");
const Q_POS: Key = opt("q_pos", Dim::Joint, Sign::Positive, 1.0, "Lyapunov weight Q on q~");
const Q_VEL: Key = opt("q_vel", Dim::Joint, Sign::Positive, 1.0, "Lyapunov weight Q on q~'");
const ACCEL: Key = opt(
    "accel_cutoff_hz",
    Dim::Scalar,
    Sign::Positive,
    50.0,
    "cutoff of the q'' estimator",
);
const RHO: Key = req("rho", Dim::Scalar, "robust gain rho >= ||uncertainty||");
const EPS: Key = req("eps", Dim::Scalar, "boundary layer epsilon");
/// Drift protections, for every adaptive law.
const SIGMA: Key = opt("sigma", Dim::Scalar, Sign::NonNegative, 0.0, "sigma-modification");
const E_MOD: Key = opt("e_mod", Dim::Scalar, Sign::NonNegative, 0.0, "e-modification");
const DEAD_ZONE: Key = opt(
    "dead_zone",
    Dim::Scalar,
    Sign::NonNegative,
    0.0,
    "adapt only while ||s|| > dead_zone",
);

/// The numeric keys of `law`, and whether the law accepts `bounds` (projection).
const KEYS_1: &[Key] = &[KP, KD];
const KEYS_2: &[Key] = &[
    KP,
    KD,
    req("ki", Dim::Joint, "integral gain K_i (stable iff K_i < K_p K_d)"),
    opt(
        "integral_limit",
        Dim::Joint,
        Sign::Positive,
        f64::INFINITY,
        "anti-windup clamp of int(q~)",
    ),
];
const KEYS_3: &[Key] = &[KP, KD];
const KEYS_4: &[Key] = &[KD, LAMBDA, GAMMA, SIGMA, E_MOD, DEAD_ZONE];
const KEYS_5: &[Key] = &[
    KP,
    KV,
    LAMBDA,
    opt(
        "kn",
        Dim::Scalar,
        Sign::NonNegative,
        0.0,
        "nonlinear gain k_n on ||q~||^2 s",
    ),
    GAMMA,
    SIGMA,
    E_MOD,
    DEAD_ZONE,
];
const KEYS_6: &[Key] = &[
    KP,
    KD,
    Q_POS,
    Q_VEL,
    GAMMA,
    ACCEL,
    opt(
        "min_inertia_eig",
        Dim::Scalar,
        Sign::Positive,
        1e-3,
        "M^ must stay >= this (projection)",
    ),
    SIGMA,
    E_MOD,
    DEAD_ZONE,
];
const KEYS_7: &[Key] = &[KP, KD, Q_POS, Q_VEL, GAMMA, ACCEL, SIGMA, E_MOD, DEAD_ZONE];
const KEYS_8: &[Key] = &[
    KD,
    LAMBDA,
    opt(
        "alpha",
        Dim::Param,
        Sign::NonNegative,
        0.0,
        "per-parameter switching gains alpha_i",
    ),
    opt(
        "k_switch",
        Dim::Joint,
        Sign::NonNegative,
        0.0,
        "per-joint switching gain K",
    ),
    opt(
        "phi",
        Dim::Scalar,
        Sign::NonNegative,
        0.0,
        "boundary layer (0 = pure sgn)",
    ),
    opt(
        "switching_gamma",
        Dim::Param,
        Sign::NonNegative,
        0.0,
        "adaptation rate of alpha (0 = fixed)",
    ),
    DEAD_ZONE,
];
const KEYS_9: &[Key] = &[KD, LAMBDA, RHO, EPS];
const KEYS_10: &[Key] = &[KP, KD, Q_POS, Q_VEL, RHO, EPS];
const KEYS_11: &[Key] = &[
    KV,
    LAMBDA,
    req("f_gain", Dim::Scalar, "weight adaptation gain F = f I"),
    opt("kappa", Dim::Scalar, Sign::NonNegative, 0.0, "e-modification kappa"),
    opt("kz", Dim::Scalar, Sign::NonNegative, 0.0, "robustifying term gain"),
    opt(
        "rbf_half_width",
        Dim::Scalar,
        Sign::Positive,
        1.0,
        "RBF centres drawn in [-w, w] per input coordinate",
    ),
];
const KEYS_12: &[Key] = &[
    KV,
    LAMBDA,
    opt(
        "f0",
        Dim::Scalar,
        Sign::NonNegative,
        0.0,
        "bound F(x): constant part f_0 >= ||g - g^|| + ...",
    ),
    opt(
        "mu2",
        Dim::Scalar,
        Sign::NonNegative,
        0.0,
        "bound F(x): mu_2 >= ||M(q)||",
    ),
    opt(
        "v_b",
        Dim::Scalar,
        Sign::NonNegative,
        0.0,
        "bound F(x): v_B >= ||C(q,q')|| / ||q'||",
    ),
    opt("f_b", Dim::Scalar, Sign::NonNegative, 0.0, "bound F(x): f_B >= ||F_v||"),
    EPS,
];

pub fn keys(law: LawId) -> (&'static [Key], bool) {
    match law {
        LawId::PdGravity | LawId::PdPlus | LawId::ComputedTorque => (KEYS_1, false),
        LawId::ComputedTorquePid => (KEYS_2, false),
        LawId::ComputedTorqueFixedInertia => (KEYS_3, false),
        LawId::SlotineLi => (KEYS_4, true),
        LawId::DesiredCompensation => (KEYS_5, true),
        LawId::AdaptiveComputedTorque => (KEYS_6, true),
        LawId::AdaptiveInverseDynamics => (KEYS_7, true),
        LawId::SlidingMode => (KEYS_8, false),
        LawId::RobustPassivity => (KEYS_9, false),
        LawId::RobustInverseDynamics => (KEYS_10, false),
        LawId::NeuralNetwork => (KEYS_11, false),
        LawId::RobustSaturation => (KEYS_12, false),
    }
}

/// How the law uses `controller.theta`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModelUse {
    /// A fixed model that must be physical (positive definite inertia).
    Physical,
    /// Initial estimates or a nominal vector: any finite values.
    AnyEstimate,
    /// Not used: the law has no model.
    None,
}

pub fn model_use(law: LawId) -> ModelUse {
    match law {
        LawId::SlotineLi | LawId::DesiredCompensation | LawId::SlidingMode | LawId::RobustPassivity => {
            ModelUse::AnyEstimate
        }
        LawId::NeuralNetwork => ModelUse::None,
        _ => ModelUse::Physical,
    }
}

/// The non-numeric keys of `law` (documented, validated in the parser).
pub fn extra_keys(law: LawId) -> &'static [&'static str] {
    match law {
        LawId::ComputedTorqueFixedInertia => &["fixed_inertia_q[joint]=0"],
        LawId::SlidingMode => &["switching=\"parameter\"|\"joint\""],
        LawId::NeuralNetwork => &["hidden=8|16|32|64 (32)", "rbf_width=1", "seed=1"],
        _ => &[],
    }
}
