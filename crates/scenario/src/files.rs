//! Which scenario files a command or test means: a file as given, a directory as its `*.toml`
//! files (not the plant descriptions, `*.plant.toml`, its scenarios may name), and the shipped
//! set (`config/` and `config/experiments/*/`).

use std::path::{Path, PathBuf};

/// Whether `f` is a plant description by its name (`*.plant.toml`).
pub fn is_plant_description(f: &Path) -> bool {
    f.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.ends_with(crate::PLANT_SUFFIX))
}

/// The `*.toml` scenario files of `dir`, sorted; an error names the directory.
fn tomls(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("cannot read directory {}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|f| f.extension().is_some_and(|x| x == "toml") && !is_plant_description(f))
        .collect();
    v.sort();
    if v.is_empty() {
        return Err(format!("{}: no *.toml scenario in this directory", dir.display()));
    }
    Ok(v)
}

/// Files as given; each directory replaced by its `*.toml` scenario files (sorted).
pub fn expand(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut files = Vec::new();
    for p in inputs {
        if p.is_dir() {
            files.extend(tomls(p)?);
        } else {
            files.push(p.clone());
        }
    }
    Ok(files)
}

/// Every shipped scenario under `config_dir`: its `*.toml` files, then those of each
/// `experiments/<set>/` directory, in sorted order.
pub fn shipped(config_dir: &Path) -> Result<Vec<PathBuf>, String> {
    let exp = config_dir.join("experiments");
    let mut sets: Vec<PathBuf> = std::fs::read_dir(&exp)
        .map_err(|e| format!("cannot read directory {}: {e}", exp.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    sets.sort();
    expand(&[vec![config_dir.to_path_buf()], sets].concat())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_set_is_found_and_an_empty_directory_is_an_error() {
        let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        let all = shipped(&config).unwrap();
        assert!(all.iter().any(|p| p.ends_with("config/lewis_slotine_li.toml")));
        assert!(all
            .iter()
            .any(|p| p.components().any(|c| c.as_os_str() == "experiments")));
        assert!(all.iter().all(|p| p.extension().is_some_and(|x| x == "toml")));
        let empty = std::env::temp_dir().join(format!("scenario-files-empty-{}", std::process::id()));
        std::fs::create_dir_all(&empty).unwrap();
        let e = expand(std::slice::from_ref(&empty)).unwrap_err();
        assert!(e.contains("no *.toml scenario"), "{e}");
        // A directory with a plant description only has no scenario.
        std::fs::write(empty.join("arm.plant.toml"), "[arm]\nmodel = \"lewis\"\n").unwrap();
        let e = expand(std::slice::from_ref(&empty)).unwrap_err();
        assert!(e.contains("no *.toml scenario"), "{e}");
        std::fs::write(empty.join("run.toml"), "").unwrap();
        assert_eq!(
            expand(std::slice::from_ref(&empty)).unwrap(),
            vec![empty.join("run.toml")]
        );
        let _ = std::fs::remove_dir_all(&empty);
    }
}
