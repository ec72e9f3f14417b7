//! The metadata records of a recording, and the names of the instance's joints and parameters.

use arm_core::model::ArmModel;
use recording::json::Names;
use recording::Source;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long to wait for the instance's registry entry when no scenario names it (its
/// controller may start after the recorder).
const REGISTRY_WAIT: Duration = Duration::from_secs(1);

pub type Records = Vec<(String, BTreeMap<String, String>)>;

/// Where the names came from, the names, and every metadata record but `recorder_end`.
pub struct Meta {
    pub names: Names,
    pub names_from: &'static str,
    pub records: Records,
}

fn map<const K: usize>(entries: [(&str, String); K]) -> BTreeMap<String, String> {
    entries.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
}

/// Names from the scenario: the controller's estimates (the law's own, or the model's
/// parameters), the truth when they are the model's parameters.
pub fn scenario_names(s: &scenario::Scenario) -> Names {
    let model_names: Vec<String> = s
        .controller_model()
        .param_names()
        .iter()
        .map(|n| n.to_string())
        .collect();
    let params = match s.controller_law() {
        Ok(law) if !law.estimates().is_empty() => law.estimate_names().iter().map(|n| n.to_string()).collect(),
        _ => model_names.clone(),
    };
    let truth = if params == model_names {
        s.controller_truth()
    } else {
        Vec::new()
    };
    Names {
        joints: s.arm.joint_names(),
        params,
        truth,
        task: Vec::new(),
    }
}

fn from_registry(i: &transport::registry::InstanceInfo) -> Names {
    Names {
        joints: i.joint_names.clone(),
        params: i.param_names.clone(),
        truth: i.param_truth.clone(),
        task: i.task_names.clone(),
    }
}

/// The names: the instance's registry entry (its controller's own), else the scenario's, else
/// generic. Without a scenario, waits up to [`REGISTRY_WAIT`] for the entry.
fn names(src: &mut dyn Source, s: Option<&scenario::Scenario>) -> (Names, &'static str) {
    let deadline = Instant::now() + if s.is_some() { Duration::ZERO } else { REGISTRY_WAIT };
    loop {
        if let Some(i) = src.info() {
            return (from_registry(&i), "registry");
        }
        if Instant::now() >= deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    match s {
        Some(s) => (scenario_names(s), "scenario"),
        None => (Names::default(), "generic"),
    }
}

/// The scenario the instance's controller describes (its path on the instance's host, and the
/// text the source read there), parsed here.
fn described(src: &mut dyn Source) -> Option<(scenario::Scenario, PathBuf, String)> {
    let path = PathBuf::from(src.info()?.scenario_file);
    let text = src.scenario_text()?;
    let s = scenario::parse(&path, &text).ok()?;
    Some((s, path, text))
}

pub fn gather(src: &mut dyn Source, instance: &str, s: Option<&scenario::Scenario>, file: Option<&Path>) -> Meta {
    let (names, names_from) = names(src, s);
    // Without --scenario, the scenario its controller describes in the registry (an absolute
    // path), so that a recording made by attaching to any instance still replays on its own.
    let described = match (s, file) {
        (Some(_), Some(_)) => None,
        _ => described(src),
    };
    let given = match (s, file) {
        (Some(s), Some(f)) => Some((s, std::fs::canonicalize(f).unwrap_or_else(|_| f.to_path_buf()), f)),
        _ => None,
    };
    let scenario = match (&described, given) {
        (Some((s, p, text)), _) => Some((s, p.clone(), text.clone())),
        (None, Some((s, path, f))) => Some((s, path, std::fs::read_to_string(f).unwrap_or_default())),
        (None, None) => None,
    };
    let mut records: Records = Vec::new();
    if let Some((s, path, text)) = scenario {
        records.push((
            "scenario".into(),
            map([
                ("path", path.display().to_string()),
                ("text", text),
                ("name", s.name.clone()),
            ]),
        ));
        records.push((
            "config".into(),
            map([
                ("resolved", format!("{s:#?}")),
                ("instance", instance.to_string()),
                ("source", src.describe()),
            ]),
        ));
    } else {
        records.push((
            "config".into(),
            map([("instance", instance.to_string()), ("source", src.describe())]),
        ));
    }
    records.push((
        "build".into(),
        map([
            ("version", env!("CARGO_PKG_VERSION").to_string()),
            ("git_commit", env!("ARMCTL_GIT_COMMIT").to_string()),
        ]),
    ));
    // The recorder's own view of the machine (scheduling, governors, isolated CPUs,
    // PREEMPT_RT): nothing is requested, only read back.
    let rt = transport::rt::apply_to_current_thread(&transport::rt::RtRequest::default());
    records.push((
        "preflight".into(),
        map([
            ("json", serde_json::to_string(&rt).unwrap_or_default()),
            ("line", rt.line()),
        ]),
    ));
    records.push((
        "names".into(),
        map([
            ("joints", serde_json::to_string(&names.joints).unwrap_or_default()),
            ("params", serde_json::to_string(&names.params).unwrap_or_default()),
            ("truth", serde_json::to_string(&names.truth).unwrap_or_default()),
            ("task", serde_json::to_string(&names.task).unwrap_or_default()),
            ("source", names_from.to_string()),
        ]),
    ));
    Meta {
        names,
        names_from,
        records,
    }
}
