//! Every armctl node and service on this machine, whatever its instance: what `armctl list`
//! and `armctl status` show next to the registry (which only knows what controllers wrote).
//! A directory listing of iceoryx2's state: never on a hot path.

use crate::ipc::Svc;
use anyhow::{anyhow, Result};
use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

/// One iceoryx2 node named `<instance>/<role>`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct NodeEntry {
    pub instance: String,
    /// `controller`, `plant`, `monitor-<pid>`, ...
    pub role: String,
    /// The process still runs; a dead node is what a killed process left behind.
    pub alive: bool,
    pub pid: Option<i64>,
}

/// Every node whose name has the `<instance>/<role>` form, sorted by instance, then role.
pub fn nodes() -> Result<Vec<NodeEntry>> {
    let config = Config::default();
    let mut out = Vec::new();
    crate::unstick::listing(|| {
        Node::<Svc>::list(&config, |state| {
            let (alive, details) = match &state {
                NodeState::Alive(v) => (true, v.details().clone()),
                NodeState::Dead(v) => (false, v.details().clone()),
                // No permission or half-made: nothing to show about it.
                _ => return CallbackProgression::Continue,
            };
            if let Some(d) = details {
                let name = d.name().to_string();
                if let Some((instance, role)) = name.split_once('/') {
                    out.push(NodeEntry {
                        instance: instance.to_string(),
                        role: role.to_string(),
                        alive,
                        pid: Some(d.process_id().value() as i64),
                    });
                }
            }
            CallbackProgression::Continue
        })
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 nodes: {e:?}"))?;
    out.sort_by(|a, b| (&a.instance, &a.role).cmp(&(&b.instance, &b.role)));
    Ok(out)
}

/// Every `armctl/<instance>/<service>` service: (instance, service), sorted.
pub fn services() -> Result<Vec<(String, String)>> {
    let config = Config::default();
    let mut out = Vec::new();
    crate::unstick::listing(|| {
        Svc::list(&config, |details| {
            let name = details.static_details.name().to_string();
            if let Some((instance, service)) = name.strip_prefix("armctl/").and_then(|r| r.split_once('/')) {
                out.push((instance.to_string(), service.to_string()));
            }
            CallbackProgression::Continue
        })
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 services: {e:?}"))?;
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_node_is_listed_under_its_instance_and_role_until_it_is_dropped() {
        let inst = format!("listing-{}", std::process::id());
        let ep = crate::ipc::Endpoint::new(&inst, "probe").unwrap();
        let _sub = ep.subscriber::<msgs::JointState>(msgs::names::JOINT_STATE).unwrap();
        let mine = |n: &NodeEntry| n.instance == inst;
        let found: Vec<NodeEntry> = nodes().unwrap().into_iter().filter(mine).collect();
        assert_eq!(
            found,
            vec![NodeEntry {
                instance: inst.clone(),
                role: "probe".into(),
                alive: true,
                pid: Some(std::process::id() as i64),
            }]
        );
        assert!(services()
            .unwrap()
            .contains(&(inst.clone(), msgs::names::JOINT_STATE.to_string())));
        drop(_sub);
        drop(ep);
        assert!(!nodes().unwrap().iter().any(mine));
    }
}
