//! What runs on this machine, as each controller describes its instance: one JSON file per
//! instance in the runtime directory, written when the controller starts and removed when it
//! ends. iceoryx2 knows the nodes and services of an instance but not what they mean (law,
//! arm, joint and parameter names); `armctl list/status/top/record` and the monitor read that
//! here. A file left by a killed controller is recognised by its dead pid.

use std::path::PathBuf;

pub use records::InstanceInfo;

/// The directory of the instance files: `$ARMCTL_RUNTIME_DIR`, else `$XDG_RUNTIME_DIR/armctl`,
/// else `/tmp/armctl-<uid>`.
pub fn runtime_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("ARMCTL_RUNTIME_DIR").filter(|d| !d.is_empty()) {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_RUNTIME_DIR").filter(|d| !d.is_empty()) {
        return PathBuf::from(d).join("armctl");
    }
    // SAFETY: getuid has no preconditions and cannot fail.
    let uid = unsafe { libc::getuid() };
    PathBuf::from(format!("/tmp/armctl-{uid}"))
}

fn path_of(instance: &str) -> PathBuf {
    runtime_dir().join(format!("{instance}.json"))
}

/// Write (or replace) the description of `info.instance`, atomically (a reader sees the old file
/// or the whole new one).
pub fn publish(info: &InstanceInfo) -> std::io::Result<PathBuf> {
    let dir = runtime_dir();
    std::fs::create_dir_all(&dir)?;
    let path = path_of(&info.instance);
    let tmp = dir.join(format!(".{}.{}.tmp", info.instance, std::process::id()));
    let text = serde_json::to_string_pretty(info).map_err(std::io::Error::other)?;
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, &path)?;
    Ok(path)
}

/// Remove the description of `instance` if this process wrote it.
pub fn withdraw(instance: &str) {
    let path = path_of(instance);
    if lookup(instance).is_some_and(|i| i.pid == std::process::id()) {
        let _ = std::fs::remove_file(path);
    }
}

/// Remove the description of `instance` if the process that wrote it has ended (a controller
/// killed before it could withdraw it); returns whether it did.
pub fn forget_dead(instance: &str) -> bool {
    match lookup(instance) {
        Some(info) if !alive(&info) => std::fs::remove_file(path_of(instance)).is_ok(),
        _ => false,
    }
}

/// The description of `instance`, if a controller wrote one (alive or not: see [`alive`]).
pub fn lookup(instance: &str) -> Option<InstanceInfo> {
    let text = std::fs::read_to_string(path_of(instance)).ok()?;
    serde_json::from_str(&text).ok()
}

/// Every description in the runtime directory, sorted by instance name.
pub fn all() -> Vec<InstanceInfo> {
    let mut out: Vec<InstanceInfo> = std::fs::read_dir(runtime_dir())
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "json"))
        .filter_map(|e| serde_json::from_str(&std::fs::read_to_string(e.path()).ok()?).ok())
        .collect();
    out.sort_by(|a: &InstanceInfo, b| a.instance.cmp(&b.instance));
    out
}

/// Whether the process that wrote `info` still runs.
pub fn alive(info: &InstanceInfo) -> bool {
    // SAFETY: kill with signal 0 only checks that the pid exists (and may be signalled).
    let r = unsafe { libc::kill(info.pid as libc::pid_t, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_description_round_trips_and_is_withdrawn_only_by_its_writer() {
        let dir = std::env::temp_dir().join(format!("armctl-registry-{}", std::process::id()));
        // One test in this binary touches the variable: no race with another.
        std::env::set_var("ARMCTL_RUNTIME_DIR", &dir);
        let mut info = InstanceInfo {
            instance: "reg-test".into(),
            pid: std::process::id(),
            started_unix_s: 1.0,
            scenario_name: "s".into(),
            scenario_file: "s.toml".into(),
            run_dir: None,
            law: "slotine_li".into(),
            arm: "lewis".into(),
            dof: 2,
            rate_hz: 1000.0,
            mode: "lockstep".into(),
            joint_names: vec!["j1".into(), "j2".into()],
            param_names: vec!["m1".into(), "m2".into()],
            param_truth: vec![0.8, 2.3],
            task_names: vec![],
        };
        publish(&info).unwrap();
        assert_eq!(lookup("reg-test"), Some(info.clone()));
        assert!(alive(&info));
        assert_eq!(all(), vec![info.clone()]);
        // Another writer's file stays.
        info.pid = 1;
        info.instance = "other".into();
        publish(&info).unwrap();
        withdraw("other");
        assert!(lookup("other").is_some());
        // pid 1 lives: not forgotten; a pid that cannot exist is.
        assert!(!forget_dead("other"));
        info.pid = i32::MAX as u32;
        publish(&info).unwrap();
        assert!(forget_dead("other") && lookup("other").is_none());
        withdraw("reg-test");
        assert!(lookup("reg-test").is_none());
        std::fs::remove_dir_all(&dir).ok();
    }
}
