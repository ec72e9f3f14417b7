//! Setting a scenario key in the scenario's TOML: walk (and create) the tables of a dotted key
//! path and put the value there. Whether the key exists and the value is valid is for the
//! scenario loader to say (it refuses unknown keys), never decided here.
//!
//! A scenario whose plant lives in a description file (`[plant] description = "FILE"`) has no
//! `[arm]`, `[conditions]` or other `[plant]` keys of its own: the loader refuses them there.
//! To vary one of those, the description is written into the scenario (inlined), its URDF path
//! made relative to the scenario's directory, so that the one effective text holds every value.

use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// Put `value` at `path` in `doc`, creating missing tables. An error names the segment that is
/// a value where a table is needed.
pub fn set(doc: &mut Table, path: &[String], value: Value) -> Result<(), String> {
    let (last, tables) = path.split_last().ok_or("empty key")?;
    let mut t = doc;
    for (k, seg) in tables.iter().enumerate() {
        let entry = t.entry(seg.clone()).or_insert_with(|| Value::Table(Table::new()));
        t = match entry {
            Value::Table(inner) => inner,
            other => {
                return Err(format!(
                    "`{}` is a {}, not a table",
                    path[..=k].join("."),
                    other.type_str()
                ))
            }
        };
    }
    t.insert(last.clone(), value);
    Ok(())
}

/// The value at `path`, if there is one.
#[cfg(test)]
pub fn get<'a>(doc: &'a Table, path: &[String]) -> Option<&'a Value> {
    let (last, tables) = path.split_last()?;
    let mut t = doc;
    for seg in tables {
        t = t.get(seg)?.as_table()?;
    }
    t.get(last)
}

/// Whether a key belongs to the plant's part (what a plant description file holds).
pub fn is_plant_key(path: &[String]) -> bool {
    match path.first().map(String::as_str) {
        Some("arm" | "conditions") => true,
        Some("plant") => path.get(1).is_some_and(|k| k != "description"),
        Some("run") => path.get(1).is_some_and(|k| k == "rate_hz"),
        _ => false,
    }
}

/// The plant description file the scenario `doc` names, relative to the scenario, if any.
pub fn description(doc: &Table) -> Option<String> {
    doc.get("plant")?.get("description")?.as_str().map(str::to_owned)
}

/// Write the plant description `desc` names into the scenario `doc` (read from
/// `scenario_file`'s directory): its `[arm]`, `[plant]`, `[conditions]` and `run.rate_hz`;
/// `plant.description` removed. A relative `arm.urdf` is re-based on the scenario's directory.
/// Returns the description's path (for messages).
pub fn inline_description(doc: &mut Table, scenario_file: &Path, desc: &str) -> Result<PathBuf, String> {
    let dir = scenario_file.parent().unwrap_or(Path::new("."));
    let path = dir.join(desc);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut plant: Table = text
        .parse()
        .map_err(|e: toml::de::Error| format!("{}: {}", path.display(), e.message().trim()))?;
    // The URDF is relative to the description: make it relative to the scenario.
    if let Some(Value::String(u)) = plant.get_mut("arm").and_then(|a| a.get_mut("urdf")) {
        if Path::new(u.as_str()).is_relative() {
            let from = Path::new(desc).parent().unwrap_or(Path::new(""));
            *u = from.join(u.as_str()).to_string_lossy().into_owned();
        }
    }
    if let Some(Value::Table(p)) = doc.get_mut("plant") {
        p.remove("description");
    }
    for table in ["arm", "plant", "conditions"] {
        if let Some(Value::Table(t)) = plant.remove(table) {
            for (k, v) in t {
                set(doc, &[table.to_string(), k], v)?;
            }
        }
    }
    if let Some(rate) = plant.get("run").and_then(|r| r.get("rate_hz")).cloned() {
        set(doc, &["run".into(), "rate_hz".into()], rate)?;
    }
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(k: &str) -> Vec<String> {
        crate::sweep::values::key_path(k).unwrap()
    }

    #[test]
    fn set_replaces_a_value_and_creates_missing_tables() {
        let mut doc: Table = "[controller]\nkd = 20.0\n[plant]\ntheta = { m1 = 0.8, m2 = 2.3 }\n"
            .parse()
            .unwrap();
        set(&mut doc, &p("controller.kd"), Value::Float(40.0)).unwrap();
        set(&mut doc, &p("plant.theta.m2"), Value::Float(3.0)).unwrap();
        set(&mut doc, &p("conditions.noise_q_std"), Value::Float(1e-3)).unwrap();
        set(&mut doc, &p("plant.theta.\"a.b\""), Value::Integer(1)).unwrap();
        assert_eq!(get(&doc, &p("controller.kd")), Some(&Value::Float(40.0)));
        assert_eq!(get(&doc, &p("plant.theta.m2")), Some(&Value::Float(3.0)));
        assert_eq!(
            get(&doc, &p("plant.theta.m1")),
            Some(&Value::Float(0.8)),
            "siblings kept"
        );
        assert_eq!(get(&doc, &p("conditions.noise_q_std")), Some(&Value::Float(1e-3)));
        assert_eq!(doc["plant"]["theta"]["a.b"], Value::Integer(1));
        // Read back from the text it serialises to.
        let back: Table = toml::to_string(&doc).unwrap().parse().unwrap();
        assert_eq!(back, doc);
    }

    #[test]
    fn a_value_in_the_way_of_a_table_is_an_error_naming_it() {
        let mut doc: Table = "[controller]\nkd = 20.0\n".parse().unwrap();
        let e = set(&mut doc, &p("controller.kd.x"), Value::Float(1.0)).unwrap_err();
        assert!(e.contains("`controller.kd` is a float"), "{e}");
    }

    #[test]
    fn plant_keys_are_told_apart() {
        assert!(is_plant_key(&p("plant.torque_limit")));
        assert!(is_plant_key(&p("conditions.seed")));
        assert!(is_plant_key(&p("arm.a1")));
        assert!(is_plant_key(&p("run.rate_hz")));
        assert!(!is_plant_key(&p("plant.description")));
        assert!(!is_plant_key(&p("run.duration_s")));
        assert!(!is_plant_key(&p("controller.kd")));
    }

    #[test]
    fn a_description_is_inlined_with_its_urdf_rebased() {
        let dir = std::env::temp_dir().join(format!("sweep-keys-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("plants")).unwrap();
        std::fs::write(
            dir.join("plants/arm.plant.toml"),
            "name = \"arm\"\n[run]\nrate_hz = 500\n[arm]\nurdf = \"../robots/a.urdf\"\n[plant]\nsubsteps = 2\n[conditions]\nseed = 3\n",
        )
        .unwrap();
        let mut doc: Table = "[run]\nduration_s = 1\n[plant]\ndescription = \"plants/arm.plant.toml\"\n"
            .parse()
            .unwrap();
        inline_description(&mut doc, &dir.join("s.toml"), "plants/arm.plant.toml").unwrap();
        assert_eq!(doc["arm"]["urdf"].as_str(), Some("plants/../robots/a.urdf"));
        assert_eq!(doc["plant"].get("description"), None);
        assert_eq!(doc["plant"]["substeps"], Value::Integer(2));
        assert_eq!(doc["conditions"]["seed"], Value::Integer(3));
        assert_eq!(doc["run"]["rate_hz"], Value::Integer(500));
        assert_eq!(doc["run"]["duration_s"], Value::Integer(1));
        assert!(doc.get("name").is_none(), "the scenario keeps its own name");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
