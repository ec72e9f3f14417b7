//! The JSON channels: each wire message as a JSON object with named fields (joints and
//! parameters by name, times in microseconds, flags and reasons as text), and the JSON Schema of
//! each channel, so Foxglove and PlotJuggler plot a recording without a plugin.
//!
//! The encoder writes into one reused buffer (no `serde_json::Value` per message): a recorder
//! encodes every message of a 1 kHz run, faster than real time in lockstep.

use crate::wire::{Wire, SERVICES};
use msgs::{command_flags, state_flags, status_flags, LatencySummary};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::fmt::Write;

/// What the numbers of an instance are called: from the instance's registry entry or its
/// scenario; missing names are generic (`q1`, `theta1`, ...).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Names {
    /// Joint names (URDF or scenario order).
    pub joints: Vec<String>,
    /// Names of `ControllerStatus::theta_hat`'s entries.
    pub params: Vec<String>,
    /// The plant's true values of those parameters, where known (else empty).
    pub truth: Vec<f64>,
    /// Task coordinates of a task-space law (`q_err` is then x~), else empty.
    pub task: Vec<String>,
}

impl Names {
    fn joint(&self, i: usize) -> String {
        self.joints.get(i).cloned().unwrap_or_else(|| format!("q{}", i + 1))
    }
    fn param(&self, i: usize) -> String {
        self.params.get(i).cloned().unwrap_or_else(|| format!("theta{}", i + 1))
    }
    /// Names of the tracking-error entries: task coordinates for a task-space law, else joints.
    fn error(&self, i: usize) -> String {
        match self.task.get(i) {
            Some(t) => t.clone(),
            None => self.joint(i),
        }
    }
}

/// Schema name of a service's JSON channel, e.g. `armctl.json.JointState`.
pub fn schema_name(type_name: &str) -> String {
    format!("armctl.json.{}", type_name.trim_start_matches("armctl::"))
}

/// Text of an event kind (`msgs::event_kind`).
pub fn event_kind_name(kind: u32) -> &'static str {
    use msgs::event_kind::*;
    match kind {
        SAFE => "safe",
        RESUMED => "resumed",
        REJECTED => "rejected state",
        PLANT_RESTARTED => "plant restarted",
        PLANT_CHANGED => "plant changed",
        PLANT_INVALID => "plant invalid",
        PLANT_RESTORED => "plant restored",
        LAW_FAULT => "law fault",
        _ => "unknown",
    }
}

/// Text of a safe reason code (`arm_core::safety::SafeReason`); "" for none.
pub fn safe_reason_name(code: u32) -> &'static str {
    arm_core::safety::SafeReason::from_wire(code).map_or("", |r| r.name())
}

/// Encodes wire messages as JSON, into a buffer it reuses.
pub struct Encoder {
    names: Names,
    buf: String,
}

impl Encoder {
    pub fn new(names: Names) -> Self {
        Self {
            names,
            buf: String::with_capacity(16 * 1024),
        }
    }
    pub fn names(&self) -> &Names {
        &self.names
    }

    /// The JSON text of `w` (valid until the next call).
    pub fn encode(&mut self, w: &Wire) -> &[u8] {
        self.buf.clear();
        let names = &self.names;
        let mut o = Obj::new(&mut self.buf);
        match w {
            Wire::JointState(m) => {
                let n = (m.dof as usize).min(msgs::MAX_DOF);
                o.uint("seq", m.seq);
                o.uint("stamp_ns", m.stamp_ns);
                o.uint("flags", m.flags as u64);
                o.boolean("end_of_run", m.flags & state_flags::END_OF_RUN != 0);
                o.boolean("torque_saturated", m.flags & state_flags::TORQUE_SATURATED != 0);
                o.named("position", &m.q[..n], |i| names.joint(i));
                o.named("velocity", &m.qd[..n], |i| names.joint(i));
                if m.flags & state_flags::HAS_MEASURED_TORQUE != 0 {
                    o.named("effort", &m.tau_measured[..n], |i| names.joint(i));
                }
            }
            Wire::TorqueCommand(m) => {
                let n = (m.dof as usize).min(msgs::MAX_DOF);
                o.uint("seq", m.seq);
                o.uint("stamp_ns", m.stamp_ns);
                o.uint("state_seq", m.state_seq);
                o.uint("flags", m.flags as u64);
                o.boolean("safe", m.flags & command_flags::SAFE != 0);
                o.boolean("final", m.flags & command_flags::FINAL != 0);
                o.named("torque", &m.tau[..n], |i| names.joint(i));
            }
            Wire::ControllerStatus(m) => {
                let n = (m.dof as usize).min(msgs::MAX_DOF);
                let p = (m.n_estimates as usize).min(msgs::MAX_PARAMS);
                o.uint("seq", m.seq);
                o.uint("stamp_ns", m.stamp_ns);
                o.num("t", m.t);
                o.text(
                    "law",
                    arm_core::law::LawId::from_u32(m.law_id).map_or("unknown", |l| l.name()),
                );
                o.uint("flags", m.flags as u64);
                o.boolean("safe_state", m.flags & status_flags::SAFE_STATE != 0);
                o.boolean("stale_state", m.flags & status_flags::STALE_STATE != 0);
                o.boolean("torque_clipped", m.flags & status_flags::TORQUE_CLIPPED != 0);
                o.boolean("finished", m.flags & status_flags::FINISHED != 0);
                o.text("safe_reason", safe_reason_name(m.safe_reason));
                o.named("error", &m.q_err[..n], |i| names.error(i));
                o.named("s", &m.s[..n], |i| names.error(i));
                o.named("torque", &m.tau[..n], |i| names.joint(i));
                o.named("estimate", &m.theta_hat[..p], |i| names.param(i));
                let known = names.truth.len().min(p);
                if known > 0 {
                    o.named("true", &names.truth[..known], |i| names.param(i));
                }
            }
            Wire::LoopTiming(m) => {
                o.uint("seq", m.seq);
                o.uint("stamp_ns", m.stamp_ns);
                o.num("period_us", m.period_ns as f64 * 1e-3);
                o.uint("ticks", m.ticks);
                o.uint("missed_ticks", m.missed_ticks);
                o.uint("stale_ticks", m.stale_ticks);
                o.boolean("lockstep", m.lockstep != 0);
                o.latency("lateness_us", &m.lateness);
                o.latency("compute_us", &m.compute);
                o.latency("state_age_us", &m.state_age);
                o.latency("tick_period_us", &m.period);
            }
            Wire::PlantTiming(m) => {
                o.uint("seq", m.seq);
                o.uint("stamp_ns", m.stamp_ns);
                o.uint("states", m.states);
                o.uint("commands", m.commands);
                o.uint("rejected_commands", m.rejected_commands);
                o.uint("timeout_periods", m.timeout_periods);
                o.latency("sensor_to_command_us", &m.sensor_to_command);
                o.latency("sensor_to_actuation_us", &m.sensor_to_actuation);
                o.latency("lateness_us", &m.lateness);
            }
            Wire::PlantInfo(m) => {
                let n = (m.dof as usize).min(msgs::MAX_DOF);
                o.uint("wire_version", m.wire_version as u64);
                o.uint("dof", m.dof as u64);
                o.num("rate_hz", m.rate_hz);
                let end = m.model.iter().position(|&b| b == 0).unwrap_or(m.model.len());
                o.text("model", core::str::from_utf8(&m.model[..end]).unwrap_or("(not UTF-8)"));
                o.num("command_timeout_us", m.command_timeout_ns as f64 * 1e-3);
                o.boolean("lockstep", m.lockstep != 0);
                o.named("tau_max", &m.tau_max[..n], |i| names.joint(i));
                o.named("qd_max", &m.qd_max[..n], |i| names.joint(i));
                o.named("q_min", &m.q_min[..n], |i| names.joint(i));
                o.named("q_max", &m.q_max[..n], |i| names.joint(i));
            }
            Wire::Event(m) => {
                o.uint("seq", m.seq);
                o.uint("stamp_ns", m.stamp_ns);
                o.num("t", m.t);
                o.text("kind", event_kind_name(m.kind));
                o.uint("kind_code", m.kind as u64);
                o.uint("code", m.code as u64);
                let reason = if m.kind == msgs::event_kind::SAFE {
                    safe_reason_name(m.code)
                } else {
                    ""
                };
                o.text("reason", reason);
                o.uint("state_seq", m.state_seq);
                o.num("value", m.value);
                o.num("threshold", m.threshold);
                o.uint("dropped", m.dropped);
            }
        }
        o.end();
        self.buf.as_bytes()
    }

    /// The JSON Schema (draft 2020-12) of the channel of service `SERVICES[index]`.
    pub fn schema(&self, index: usize) -> String {
        schema(index, &self.names).to_string()
    }
}

/// Writes one flat-ish JSON object into a string (keys are escaped; non-finite numbers are
/// `null`, which JSON cannot spell otherwise).
struct Obj<'a> {
    s: &'a mut String,
    first: bool,
}

impl<'a> Obj<'a> {
    fn new(s: &'a mut String) -> Self {
        s.push('{');
        Self { s, first: true }
    }
    fn key(&mut self, k: &str) {
        if !self.first {
            self.s.push(',');
        }
        self.first = false;
        quote(self.s, k);
        self.s.push(':');
    }
    fn uint(&mut self, k: &str, v: u64) {
        self.key(k);
        let _ = write!(self.s, "{v}");
    }
    fn num(&mut self, k: &str, v: f64) {
        self.key(k);
        number(self.s, v);
    }
    fn boolean(&mut self, k: &str, v: bool) {
        self.key(k);
        self.s.push_str(if v { "true" } else { "false" });
    }
    fn text(&mut self, k: &str, v: &str) {
        self.key(k);
        quote(self.s, v);
    }
    fn named(&mut self, k: &str, v: &[f64], name: impl Fn(usize) -> String) {
        self.key(k);
        let mut inner = Obj::new(self.s);
        for (i, x) in v.iter().enumerate() {
            inner.num(&name(i), *x);
        }
        inner.end();
    }
    fn latency(&mut self, k: &str, l: &LatencySummary) {
        self.key(k);
        let mut inner = Obj::new(self.s);
        let us = |ns: u64| ns as f64 * 1e-3;
        inner.uint("count", l.count);
        inner.num("p50", us(l.p50_ns));
        inner.num("p90", us(l.p90_ns));
        inner.num("p99", us(l.p99_ns));
        inner.num("p999", us(l.p999_ns));
        inner.num("p9999", us(l.p9999_ns));
        inner.num("max", us(l.max_ns));
        inner.num("mean", l.mean_ns * 1e-3);
        inner.end();
    }
    fn end(self) {
        self.s.push('}');
    }
}

fn number(s: &mut String, v: f64) {
    if v.is_finite() {
        // Display is the shortest text that parses back to the same f64.
        let _ = write!(s, "{v}");
    } else {
        s.push_str("null");
    }
}

fn quote(s: &mut String, v: &str) {
    s.push('"');
    for c in v.chars() {
        match c {
            '"' => s.push_str("\\\""),
            '\\' => s.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(s, "\\u{:04x}", c as u32);
            }
            c => s.push(c),
        }
    }
    s.push('"');
}

// ---- schemas ----

fn number_or_null() -> Value {
    json!({"type": ["number", "null"]})
}
fn uint() -> Value {
    json!({"type": "integer", "minimum": 0})
}
fn boolean() -> Value {
    json!({"type": "boolean"})
}
fn string() -> Value {
    json!({"type": "string"})
}

/// An object of numbers keyed by name: the names known are listed, others are numbers too.
fn named(desc: &str, names: &[String]) -> Value {
    let props: serde_json::Map<String, Value> = names.iter().map(|n| (n.clone(), number_or_null())).collect();
    json!({"type": "object", "description": desc, "properties": props, "additionalProperties": number_or_null()})
}

fn latency(desc: &str) -> Value {
    let mut props = serde_json::Map::new();
    props.insert("count".into(), uint());
    for k in ["p50", "p90", "p99", "p999", "p9999", "max", "mean"] {
        props.insert(k.into(), number_or_null());
    }
    json!({"type": "object", "description": desc, "properties": props,
           "required": ["count", "p50", "p90", "p99", "p999", "p9999", "max", "mean"], "additionalProperties": false})
}

fn object(title: &str, props: Vec<(&str, Value)>, required: &[&str]) -> Value {
    let map: serde_json::Map<String, Value> = props.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": map,
        "required": required,
        "additionalProperties": false,
    })
}

fn schema(index: usize, n: &Names) -> Value {
    let joints: Vec<String> = (0..n.joints.len().max(1)).map(|i| n.joint(i)).collect();
    let errors: Vec<String> = if n.task.is_empty() {
        joints.clone()
    } else {
        n.task.clone()
    };
    let params: Vec<String> = (0..n.params.len()).map(|i| n.param(i)).collect();
    let (service, type_name) = SERVICES[index];
    let title = format!("{type_name} on {service} (docs/WIRE.md, docs/RECORDING.md)");
    match index {
        0 => object(
            &title,
            vec![
                ("seq", uint()),
                ("stamp_ns", uint()),
                ("flags", uint()),
                ("end_of_run", boolean()),
                ("torque_saturated", boolean()),
                ("position", named("joint positions q, rad (or m)", &joints)),
                ("velocity", named("joint velocities q', rad/s", &joints)),
                ("effort", named("measured joint torques, N m", &joints)),
            ],
            &["seq", "stamp_ns", "flags", "position", "velocity"],
        ),
        1 => object(
            &title,
            vec![
                ("seq", uint()),
                ("stamp_ns", uint()),
                ("state_seq", uint()),
                ("flags", uint()),
                ("safe", boolean()),
                ("final", boolean()),
                ("torque", named("commanded joint torques tau, N m", &joints)),
            ],
            &["seq", "stamp_ns", "state_seq", "flags", "safe", "final", "torque"],
        ),
        2 => object(
            &title,
            vec![
                ("seq", uint()),
                ("stamp_ns", uint()),
                ("t", number_or_null()),
                ("law", string()),
                ("flags", uint()),
                ("safe_state", boolean()),
                ("stale_state", boolean()),
                ("torque_clipped", boolean()),
                ("finished", boolean()),
                ("safe_reason", string()),
                (
                    "error",
                    named("tracking error q~ = q - q_d (x~ for a task-space law)", &errors),
                ),
                ("s", named("sliding variable s = q~' + Lambda q~", &errors)),
                ("torque", named("last commanded torque, N m", &joints)),
                ("estimate", named("the law's estimates theta^", &params)),
                ("true", named("the plant's true parameters theta, where known", &params)),
            ],
            &[
                "seq",
                "stamp_ns",
                "t",
                "law",
                "flags",
                "safe_state",
                "error",
                "s",
                "torque",
                "estimate",
            ],
        ),
        3 => object(
            &title,
            vec![
                ("seq", uint()),
                ("stamp_ns", uint()),
                ("period_us", number_or_null()),
                ("ticks", uint()),
                ("missed_ticks", uint()),
                ("stale_ticks", uint()),
                ("lockstep", boolean()),
                ("lateness_us", latency("wake-up time minus deadline, us")),
                ("compute_us", latency("wake-up to torque published, us")),
                ("state_age_us", latency("age of the joint state used, us")),
                ("tick_period_us", latency("time between ticks, us")),
            ],
            &["seq", "stamp_ns", "ticks", "lateness_us", "compute_us", "state_age_us"],
        ),
        4 => object(
            &title,
            vec![
                ("seq", uint()),
                ("stamp_ns", uint()),
                ("states", uint()),
                ("commands", uint()),
                ("rejected_commands", uint()),
                ("timeout_periods", uint()),
                ("sensor_to_command_us", latency("state stamp to command sent, us")),
                ("sensor_to_actuation_us", latency("state stamp to command applied, us")),
                ("lateness_us", latency("the plant's wake-up lateness, us")),
            ],
            &["seq", "stamp_ns", "states", "commands"],
        ),
        5 => object(
            &title,
            vec![
                ("wire_version", uint()),
                ("dof", uint()),
                ("rate_hz", number_or_null()),
                ("model", string()),
                ("command_timeout_us", number_or_null()),
                ("lockstep", boolean()),
                ("tau_max", named("torque limits, N m (null: none)", &joints)),
                ("qd_max", named("velocity limits, rad/s (null: none)", &joints)),
                ("q_min", named("lower position limits (null: none)", &joints)),
                ("q_max", named("upper position limits (null: none)", &joints)),
            ],
            &["wire_version", "dof", "rate_hz", "model"],
        ),
        _ => object(
            &title,
            vec![
                ("seq", uint()),
                ("stamp_ns", uint()),
                ("t", number_or_null()),
                ("kind", string()),
                ("kind_code", uint()),
                ("code", uint()),
                ("reason", string()),
                ("state_seq", uint()),
                ("value", number_or_null()),
                ("threshold", number_or_null()),
                ("dropped", uint()),
            ],
            &["seq", "stamp_ns", "t", "kind", "code"],
        ),
    }
}

/// Topic, schema name and JSON Schema of the recorder's own channel (`/recorder`: counts each
/// second).
pub const RECORDER_TOPIC: &str = "/recorder";
pub fn recorder_schema() -> String {
    let counts = json!({"type": "object", "additionalProperties": uint()});
    object(
        "armctl record: what the recorder received and lost so far (docs/RECORDING.md)",
        vec![
            ("received", counts.clone()),
            ("lost_in_transport", counts.clone()),
            ("lost_in_queue", counts.clone()),
            // A remote source's: dropped by the gateway (lost), decimated by it (not lost).
            ("lost_upstream", counts.clone()),
            ("decimated", counts.clone()),
            ("queue_high_water", uint()),
            ("buffer_size", counts),
        ],
        &["received", "lost_in_transport", "lost_in_queue"],
    )
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_json_with_named_fields_and_null_for_non_finite() {
        let names = Names {
            joints: vec!["shoulder".into(), "elbow \"2\"".into()],
            params: vec!["m1".into(), "m2".into()],
            truth: vec![0.8, 2.3],
            task: vec![],
        };
        let mut e = Encoder::new(names);
        let mut st = msgs::ControllerStatus {
            dof: 2,
            n_estimates: 2,
            safe_reason: 1,
            ..Default::default()
        };
        st.theta_hat[0] = 0.125;
        st.q_err[1] = f64::NAN;
        let v: Value = serde_json::from_slice(e.encode(&Wire::ControllerStatus(st))).unwrap();
        assert_eq!(v["estimate"]["m1"], 0.125);
        assert_eq!(v["true"]["m2"], 2.3);
        assert!(v["error"]["elbow \"2\""].is_null());
        assert_eq!(v["safe_reason"], "stale state");
        // A number survives the text exactly.
        let mut js = msgs::JointState {
            dof: 2,
            ..Default::default()
        };
        js.q[0] = 0.1 + 0.2;
        let v: Value = serde_json::from_slice(e.encode(&Wire::JointState(js))).unwrap();
        assert_eq!(
            v["position"]["shoulder"].as_f64().unwrap().to_bits(),
            (0.1f64 + 0.2).to_bits()
        );
        assert!(v.get("effort").is_none(), "no measured torque flag, no effort");
    }

    #[test]
    fn generic_names_when_none_are_known() {
        let mut e = Encoder::new(Names::default());
        let c = msgs::TorqueCommand {
            dof: 3,
            ..Default::default()
        };
        let v: Value = serde_json::from_slice(e.encode(&Wire::TorqueCommand(c))).unwrap();
        let keys: Vec<&String> = v["torque"].as_object().unwrap().keys().collect();
        assert_eq!(keys, ["q1", "q2", "q3"]);
        for i in 0..SERVICES.len() {
            let s: Value = serde_json::from_str(&e.schema(i)).unwrap();
            assert_eq!(s["type"], "object", "{i}");
        }
    }
}
