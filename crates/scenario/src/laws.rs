//! The law registry: which keys each control law takes in `[controller]`, one entry per law,
//! so that a given key a law does not use is an error (never silently ignored), a missing
//! required one is named, and the builder reads each key through its constant.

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
    /// One per task coordinate (or one number for all): the task-space laws' gains.
    Task,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sign {
    Positive,
    NonNegative,
    /// Any finite value (an offset such as H_c).
    Any,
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

pub const KP: Key = req("kp", Dim::Joint, "position gain K_p");
pub const KD: Key = req("kd", Dim::Joint, "velocity / s gain K_d (K_D)");
pub const KV: Key = req("kv", Dim::Joint, "gain K_v on s");
pub const LAMBDA: Key = req("lambda", Dim::Joint, "sliding-surface slope Lambda");
pub const GAMMA: Key = req("gamma", Dim::Param, "adaptation gain Gamma (diagonal)");
pub const Q_POS: Key = opt("q_pos", Dim::Joint, Sign::Positive, 1.0, "Lyapunov weight Q on q~");
pub const Q_VEL: Key = opt("q_vel", Dim::Joint, Sign::Positive, 1.0, "Lyapunov weight Q on q~'");
pub const ACCEL_CUTOFF_HZ: Key = opt(
    "accel_cutoff_hz",
    Dim::Scalar,
    Sign::Positive,
    50.0,
    "cutoff of the q'' estimator",
);
pub const RHO: Key = req("rho", Dim::Scalar, "robust gain rho >= ||uncertainty||");
pub const EPS: Key = req("eps", Dim::Scalar, "boundary layer epsilon");
/// Drift protections, for every adaptive law.
pub const SIGMA: Key = opt("sigma", Dim::Scalar, Sign::NonNegative, 0.0, "sigma-modification");
pub const E_MOD: Key = opt("e_mod", Dim::Scalar, Sign::NonNegative, 0.0, "e-modification");
pub const DEAD_ZONE: Key = opt(
    "dead_zone",
    Dim::Scalar,
    Sign::NonNegative,
    0.0,
    "adapt only while ||s|| > dead_zone",
);
pub const KI: Key = req("ki", Dim::Joint, "integral gain K_i (stable iff K_i < K_p K_d)");
pub const INTEGRAL_LIMIT: Key = opt(
    "integral_limit",
    Dim::Joint,
    Sign::Positive,
    f64::INFINITY,
    "anti-windup clamp of int(q~)",
);
pub const KN: Key = opt(
    "kn",
    Dim::Scalar,
    Sign::NonNegative,
    0.0,
    "nonlinear gain k_n on ||q~||^2 s",
);
pub const MIN_INERTIA_EIG: Key = opt(
    "min_inertia_eig",
    Dim::Scalar,
    Sign::Positive,
    1e-3,
    "M^ must stay >= this (projection)",
);
pub const ALPHA: Key = opt(
    "alpha",
    Dim::Param,
    Sign::NonNegative,
    0.0,
    "per-parameter switching gains alpha_i",
);
pub const K_SWITCH: Key = opt(
    "k_switch",
    Dim::Joint,
    Sign::NonNegative,
    0.0,
    "per-joint switching gain K",
);
pub const PHI: Key = opt(
    "phi",
    Dim::Scalar,
    Sign::NonNegative,
    0.0,
    "boundary layer (0 = pure sgn)",
);
pub const SWITCHING_GAMMA: Key = opt(
    "switching_gamma",
    Dim::Param,
    Sign::NonNegative,
    0.0,
    "adaptation rate of alpha (0 = fixed)",
);
pub const F_GAIN: Key = req("f_gain", Dim::Scalar, "weight adaptation gain F = f I");
pub const KAPPA: Key = opt("kappa", Dim::Scalar, Sign::NonNegative, 0.0, "e-modification kappa");
pub const KZ: Key = opt("kz", Dim::Scalar, Sign::NonNegative, 0.0, "robustifying term gain");
pub const RBF_HALF_WIDTH: Key = opt(
    "rbf_half_width",
    Dim::Scalar,
    Sign::Positive,
    1.0,
    "RBF centres drawn in [-w, w] per input coordinate",
);
pub const F0: Key = opt(
    "f0",
    Dim::Scalar,
    Sign::NonNegative,
    0.0,
    "bound F(x): constant part f_0 >= ||g - g^|| + ...",
);
pub const MU2: Key = opt(
    "mu2",
    Dim::Scalar,
    Sign::NonNegative,
    0.0,
    "bound F(x): mu_2 >= ||M(q)||",
);
pub const V_B: Key = opt(
    "v_b",
    Dim::Scalar,
    Sign::NonNegative,
    0.0,
    "bound F(x): v_B >= ||C(q,q')|| / ||q'||",
);
pub const F_B: Key = opt("f_b", Dim::Scalar, Sign::NonNegative, 0.0, "bound F(x): f_B >= ||F_v||");

// The task-space laws' keys: the same names as in joint space, one value per task coordinate.
const fn task(name: &'static str, doc: &'static str) -> Key {
    req(name, Dim::Task, doc)
}
pub const T_KP: Key = task("kp", "task-space position gain K_p (K_0)");
pub const T_KD: Key = task("kd", "task-space velocity gain K_d (K_1), or K on r");
pub const T_KI: Key = task("ki", "task-space integral gain K_i");
pub const T_INTEGRAL_LIMIT: Key = Key {
    dim: Dim::Task,
    ..INTEGRAL_LIMIT
};
pub const T_LAMBDA: Key = task("lambda", "task-space slope Lambda of r = x~' + Lambda x~");
pub const T_Q_POS: Key = Key {
    dim: Dim::Task,
    ..Q_POS
};
pub const T_Q_VEL: Key = Key {
    dim: Dim::Task,
    ..Q_VEL
};
pub const H_C: Key = Key {
    name: "h_c",
    dim: Dim::Task,
    sign: Sign::Any,
    default: Some(0.0),
    doc: "approximate IDC: the fixed H_c used instead of C_x(x, x') x'",
};
pub const R_U: Key = Key {
    name: "r_u",
    dim: Dim::Task,
    sign: Sign::Positive,
    default: Some(1.0),
    doc: "H-infinity: control weight r_u in z = [q_pos x~; q_vel x~'; r_u delta_a]",
};
pub const HINF_GAMMA: Key = opt(
    "hinf_gamma",
    Dim::Scalar,
    Sign::NonNegative,
    0.0,
    "H-infinity attenuation level gamma (0: the smallest feasible times 1.1)",
);
pub const STIFFNESS_T: Key = opt(
    "stiffness_translational",
    Dim::Scalar,
    Sign::Positive,
    150.0,
    "Cartesian stiffness, N/m (damping 2 sqrt(K))",
);
pub const STIFFNESS_R: Key = opt(
    "stiffness_rotational",
    Dim::Scalar,
    Sign::Positive,
    10.0,
    "Cartesian rotational stiffness, N m/rad (damping 2 sqrt(K))",
);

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

/// One law's entry in the registry: everything the scenario parser and the builder need to know
/// about its settings. Adding a law = its file in arm-core, its `LawId`, one entry here, one
/// arm of `Scenario::build_law` (which reads the keys through these constants, so a misspelt
/// key does not compile, and `every_law_reads_exactly_its_keys` checks the two agree).
#[derive(Debug, Clone, Copy)]
pub struct LawEntry {
    pub id: LawId,
    /// Its numeric keys in `[controller]`; any other given key is an error.
    pub keys: &'static [Key],
    /// Whether it adapts model parameters (and so takes `bounds`, a projection box).
    pub bounds: bool,
    pub model: ModelUse,
    /// Its non-numeric keys (validated in the parser), for the docs.
    pub extra: &'static [&'static str],
}

const fn entry(id: LawId, keys: &'static [Key], bounds: bool, model: ModelUse) -> LawEntry {
    LawEntry {
        id,
        keys,
        bounds,
        model,
        extra: &[],
    }
}

const ADAPT: [Key; 3] = [SIGMA, E_MOD, DEAD_ZONE];

/// Every law, in `LawId::ALL`'s order.
pub const REGISTRY: [LawEntry; 24] = [
    entry(LawId::PdGravity, &[KP, KD], false, ModelUse::Physical),
    entry(LawId::ComputedTorque, &[KP, KD], false, ModelUse::Physical),
    entry(
        LawId::SlotineLi,
        &[KD, LAMBDA, GAMMA, ADAPT[0], ADAPT[1], ADAPT[2]],
        true,
        ModelUse::AnyEstimate,
    ),
    entry(LawId::PdPlus, &[KP, KD], false, ModelUse::Physical),
    entry(
        LawId::ComputedTorquePid,
        &[KP, KD, KI, INTEGRAL_LIMIT],
        false,
        ModelUse::Physical,
    ),
    LawEntry {
        extra: &["fixed_inertia_q[joint]=0"],
        ..entry(LawId::ComputedTorqueFixedInertia, &[KP, KD], false, ModelUse::Physical)
    },
    entry(
        LawId::AdaptiveComputedTorque,
        &[
            KP,
            KD,
            Q_POS,
            Q_VEL,
            GAMMA,
            ACCEL_CUTOFF_HZ,
            MIN_INERTIA_EIG,
            ADAPT[0],
            ADAPT[1],
            ADAPT[2],
        ],
        true,
        ModelUse::Physical,
    ),
    entry(
        LawId::AdaptiveInverseDynamics,
        &[
            KP,
            KD,
            Q_POS,
            Q_VEL,
            GAMMA,
            ACCEL_CUTOFF_HZ,
            ADAPT[0],
            ADAPT[1],
            ADAPT[2],
        ],
        true,
        ModelUse::Physical,
    ),
    entry(
        LawId::DesiredCompensation,
        &[KP, KV, LAMBDA, KN, GAMMA, ADAPT[0], ADAPT[1], ADAPT[2]],
        true,
        ModelUse::AnyEstimate,
    ),
    LawEntry {
        extra: &["switching=\"parameter\"|\"joint\""],
        ..entry(
            LawId::SlidingMode,
            &[KD, LAMBDA, ALPHA, K_SWITCH, PHI, SWITCHING_GAMMA, DEAD_ZONE],
            false,
            ModelUse::AnyEstimate,
        )
    },
    entry(
        LawId::RobustPassivity,
        &[KD, LAMBDA, RHO, EPS],
        false,
        ModelUse::AnyEstimate,
    ),
    entry(
        LawId::RobustInverseDynamics,
        &[KP, KD, Q_POS, Q_VEL, RHO, EPS],
        false,
        ModelUse::Physical,
    ),
    LawEntry {
        extra: &["hidden=8|16|32|64 (32)", "rbf_width=1", "seed=1"],
        ..entry(
            LawId::NeuralNetwork,
            &[KV, LAMBDA, F_GAIN, KAPPA, KZ, RBF_HALF_WIDTH],
            false,
            ModelUse::None,
        )
    },
    entry(
        LawId::RobustSaturation,
        &[KV, LAMBDA, F0, MU2, V_B, F_B, EPS],
        false,
        ModelUse::Physical,
    ),
    entry(LawId::TaskPd, &[T_KP, T_KD], false, ModelUse::None),
    entry(LawId::TaskPdGravity, &[T_KP, T_KD], false, ModelUse::Physical),
    entry(
        LawId::TaskIdcPid,
        &[T_KP, T_KD, T_KI, T_INTEGRAL_LIMIT],
        false,
        ModelUse::Physical,
    ),
    LawEntry {
        extra: &["inertia=\"full\"|\"fixed\""],
        ..entry(
            LawId::TaskApproxIdcRobust,
            &[T_KP, T_KD, T_Q_POS, T_Q_VEL, RHO, EPS, H_C],
            false,
            ModelUse::Physical,
        )
    },
    LawEntry {
        extra: &["inertia=\"full\"|\"fixed\""],
        ..entry(
            LawId::TaskApproxIdcHinf,
            &[T_Q_POS, T_Q_VEL, R_U, HINF_GAMMA, H_C],
            false,
            ModelUse::Physical,
        )
    },
    entry(
        LawId::TaskAdaptiveIdc,
        &[
            T_KP,
            T_KD,
            T_Q_POS,
            T_Q_VEL,
            GAMMA,
            ACCEL_CUTOFF_HZ,
            MIN_INERTIA_EIG,
            ADAPT[0],
            ADAPT[1],
            ADAPT[2],
        ],
        true,
        ModelUse::Physical,
    ),
    entry(LawId::TaskPassivity, &[T_KD, T_LAMBDA], false, ModelUse::Physical),
    entry(
        LawId::TaskRobustPassivity,
        &[T_KD, T_LAMBDA, RHO, EPS],
        false,
        ModelUse::AnyEstimate,
    ),
    entry(
        LawId::TaskAdaptivePassivity,
        &[T_KD, T_LAMBDA, GAMMA, ADAPT[0], ADAPT[1], ADAPT[2]],
        true,
        ModelUse::AnyEstimate,
    ),
    LawEntry {
        extra: &["gravity=true|false (true)"],
        ..entry(
            LawId::CartesianImpedance,
            &[STIFFNESS_T, STIFFNESS_R],
            false,
            ModelUse::Physical,
        )
    },
];

/// The registry entry of `law`.
pub fn entry_of(law: LawId) -> &'static LawEntry {
    REGISTRY
        .iter()
        .find(|e| e.id == law)
        .expect("every LawId has a registry entry (tested)")
}

/// The numeric keys of `law`, and whether the law accepts `bounds` (projection).
pub fn keys(law: LawId) -> (&'static [Key], bool) {
    let e = entry_of(law);
    (e.keys, e.bounds)
}

pub fn model_use(law: LawId) -> ModelUse {
    entry_of(law).model
}

/// The non-numeric keys of `law` (documented, validated in the parser).
pub fn extra_keys(law: LawId) -> &'static [&'static str] {
    entry_of(law).extra
}

#[cfg(test)]
thread_local! {
    static READ: std::cell::RefCell<Vec<&'static str>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Test builds: the keys a builder read, for `every_law_reads_exactly_its_keys`.
#[cfg(test)]
pub(crate) fn note_read(key: &'static str) {
    READ.with(|r| r.borrow_mut().push(key));
}

#[cfg(test)]
pub(crate) fn take_reads() -> Vec<&'static str> {
    READ.with(|r| std::mem::take(&mut *r.borrow_mut()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_registry_has_every_law_once_in_order() {
        assert_eq!(REGISTRY.len(), LawId::ALL.len());
        for (e, id) in REGISTRY.iter().zip(LawId::ALL) {
            assert_eq!(e.id, id);
            let mut names: Vec<_> = e.keys.iter().map(|k| k.name).collect();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), e.keys.len(), "{}: a key twice", id.name());
        }
    }
}
