//! What a replay or an export starts from: the recording, the names of its joints and
//! parameters, and the scenario it was recorded with (metadata `scenario`, or `--scenario`),
//! with `--law-override`s applied.

use recording::Recording;
use std::path::{Path, PathBuf};

/// Read a recording; any failure is bad input (exit 2).
pub fn open(path: &Path) -> Result<Recording, String> {
    let rec = recording::read(path).map_err(|e| format!("{e:#}"))?;
    if rec.messages.is_empty() {
        return Err(format!("{}: holds no wire messages", path.display()));
    }
    Ok(rec)
}

/// Joint, parameter and task-coordinate names of a recording: the metadata `names` record,
/// else generic (`q1..`, `theta1..`).
#[derive(Debug, Clone, Default)]
pub struct Names {
    pub joints: Vec<String>,
    pub params: Vec<String>,
    pub truth: Vec<f64>,
    pub task: Vec<String>,
}

impl Names {
    pub fn of(rec: &Recording, dof: usize, n_params: usize) -> Names {
        fn list<T: serde::de::DeserializeOwned>(rec: &Recording, key: &str) -> Vec<T> {
            rec.meta("names", key)
                .and_then(|t| serde_json::from_str(t).ok())
                .unwrap_or_default()
        }
        let mut n = Names {
            joints: list(rec, "joints"),
            params: list(rec, "params"),
            truth: list(rec, "truth"),
            task: list(rec, "task"),
        };
        if n.joints.len() != dof {
            n.joints = (1..=dof).map(|j| format!("q{j}")).collect();
        }
        if n.params.len() != n_params {
            n.params = (1..=n_params).map(|k| format!("theta{k}")).collect();
            n.truth.clear();
        }
        n
    }
}

/// The scenario file a replay's controller reads. A file written for the replay (the recorded
/// text, or overrides applied) lies next to the file it stands for, so the paths inside it
/// (`[arm] urdf`, `[plant] description`) resolve as they did; it is removed when dropped.
pub struct ScenarioFile {
    pub path: PathBuf,
    written: bool,
}

impl Drop for ScenarioFile {
    fn drop(&mut self) {
        if self.written {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Where the recording's scenario is: `explicit` (`--scenario`) wins; else the metadata's
/// `path` when that file still holds the recorded `text`; else the recorded `text`, written
/// next to `path` (or into `spare_dir` when that directory is gone). `overrides` are
/// `KEY=VALUE` settings of `[controller]`. Errors are bad input.
pub fn scenario_file(
    rec: &Recording,
    explicit: Option<&Path>,
    overrides: &[String],
    spare_dir: &Path,
) -> Result<ScenarioFile, String> {
    let (base, text) = match explicit {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
            (p.to_path_buf(), text)
        }
        None => {
            let text = rec
                .meta("scenario", "text")
                .ok_or("the recording has no scenario (metadata record `scenario`): pass --scenario FILE")?;
            let path = PathBuf::from(rec.meta("scenario", "path").unwrap_or("scenario.toml"));
            (path, text.to_string())
        }
    };
    let unchanged = std::fs::read_to_string(&base).is_ok_and(|t| t == text);
    if overrides.is_empty() && unchanged {
        return Ok(ScenarioFile {
            path: base,
            written: false,
        });
    }
    let text = if overrides.is_empty() {
        text
    } else {
        apply_overrides(&text, overrides).map_err(|e| format!("--law-override: {e}"))?
    };
    let stem = base
        .file_stem()
        .map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
    let name = format!(".{stem}.replay-{}.toml", std::process::id());
    let dir = base.parent().filter(|d| d.is_dir()).unwrap_or(spare_dir);
    let mut path = dir.join(&name);
    if std::fs::write(&path, &text).is_err() {
        path = spare_dir.join(&name);
        std::fs::write(&path, &text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(ScenarioFile { path, written: true })
}

/// `text` with each `KEY=VALUE` set in `[controller]` (`KEY` may be dotted: `theta.m1=0.5`;
/// `VALUE` is a TOML value, or a bare word taken as a string: `law=pd_gravity`; an empty
/// `VALUE` removes the key: `lambda=`, for a law that does not take it).
pub fn apply_overrides(text: &str, overrides: &[String]) -> Result<String, String> {
    let mut doc: toml::Table = toml::from_str(text).map_err(|e| format!("the scenario is not TOML: {e}"))?;
    for o in overrides {
        let (key, value) = o.split_once('=').ok_or_else(|| format!("{o:?} is not KEY=VALUE"))?;
        let (key, value) = (key.trim(), value.trim());
        let path: Vec<&str> = key.split('.').collect();
        if key.is_empty() || path.iter().any(|p| p.is_empty()) {
            return Err(format!("{o:?}: empty key"));
        }
        let value = (!value.is_empty()).then(|| {
            toml::from_str::<toml::Table>(&format!("v = {value}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(value.to_string()))
        });
        let mut table = &mut doc;
        for part in std::iter::once("controller").chain(path[..path.len() - 1].iter().copied()) {
            let entry = table
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(Default::default()));
            table = entry
                .as_table_mut()
                .ok_or_else(|| format!("{o:?}: {part} is not a table"))?;
        }
        let key = path[path.len() - 1].to_string();
        match value {
            Some(v) => {
                table.insert(key, v);
            }
            None => {
                table.remove(&key);
            }
        }
    }
    toml::to_string(&doc).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_set_controller_keys_as_toml_values_or_bare_words() {
        let text = "name = \"x\"\n[controller]\nlaw = \"slotine_li\"\nkd = 20.0\ntheta = { m1 = 0.0, m2 = 0.0 }\n";
        let set = ["law=pd_gravity", "kp=[1, 2.5]", "theta.m1=0.5", "kd=", "lambda="].map(String::from);
        let out = apply_overrides(text, &set).unwrap();
        let t: toml::Table = toml::from_str(&out).unwrap();
        let c = t["controller"].as_table().unwrap();
        assert_eq!(c["law"].as_str(), Some("pd_gravity"));
        assert_eq!(c["kp"].as_array().unwrap()[1].as_float(), Some(2.5));
        assert!(!c.contains_key("kd"), "{out}");
        assert_eq!(c["theta"]["m1"].as_float(), Some(0.5));
        assert_eq!(c["theta"]["m2"].as_float(), Some(0.0));
        for bad in ["kd", "=1", "law.x=1", "theta..m1=1"] {
            assert!(apply_overrides(text, &[bad.into()]).is_err(), "{bad} accepted");
        }
    }
}
