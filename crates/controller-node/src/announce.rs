//! The controller's description of its instance in the machine's registry
//! (`transport::registry`): written once the law, arm and names are known, removed when the
//! run ends however it ends (the guard's drop runs on every return path and on unwinding; only
//! a `kill -9` leaves the file, and its dead pid tells `armctl list` so).

use scenario::Scenario;
use transport::registry::{self, InstanceInfo};

/// Withdraws the description when dropped.
pub struct Announced {
    instance: String,
}

impl Drop for Announced {
    fn drop(&mut self) {
        registry::withdraw(&self.instance);
    }
}

/// Publish what `armctl list/status`, the recorder and the monitor need to name things.
/// `param_names` / `truth` are the law's estimates and the plant's values of them (empty when
/// the estimates are not model parameters). A registry that cannot be written costs the run
/// nothing but its description: logged, not fatal.
pub fn announce(
    s: &Scenario,
    args: &crate::Args,
    law: &str,
    param_names: &[String],
    truth: &[f64],
) -> Option<Announced> {
    let info = InstanceInfo {
        instance: args.instance.clone(),
        pid: std::process::id(),
        started_unix_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64()),
        scenario_name: s.name.clone(),
        // Absolute, so a recorder or replay started elsewhere finds the same file.
        scenario_file: std::fs::canonicalize(&s.file)
            .unwrap_or_else(|_| s.file.clone())
            .display()
            .to_string(),
        run_dir: args.out.as_ref().map(|d| d.display().to_string()),
        law: law.to_string(),
        arm: s.arm.name().to_string(),
        dof: s.dof(),
        rate_hz: s.rate_hz,
        mode: if args.lockstep { "lockstep" } else { "realtime" }.to_string(),
        joint_names: s.arm.joint_names(),
        param_names: param_names.to_vec(),
        param_truth: truth.to_vec(),
        task_names: s
            .task
            .as_ref()
            .map(|t| t.coordinates.iter().map(|c| c.to_string()).collect())
            .unwrap_or_default(),
    };
    match registry::publish(&info) {
        Ok(_) => Some(Announced {
            instance: info.instance,
        }),
        Err(e) => {
            tracing::warn!(
                "cannot describe instance {} in {}: {e}",
                info.instance,
                registry::runtime_dir().display()
            );
            None
        }
    }
}
