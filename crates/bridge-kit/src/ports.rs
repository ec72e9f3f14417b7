//! The plant's iceoryx2 ports on one instance.

use anyhow::Result;
use msgs::{names, JointState, PlantInfo, PlantTiming, TorqueCommand};
use transport::ipc::{Endpoint, Pub, Sub};

/// JointState, PlantTiming and PlantInfo out, TorqueCommand in. Each stream has one publisher:
/// opening a second plant on the same instance fails here, with a message naming the service.
pub struct PlantPorts {
    pub state: Pub<JointState>,
    pub command: Sub<TorqueCommand>,
    pub timing: Pub<PlantTiming>,
    pub info: Pub<PlantInfo>,
    // Last: the ports are dropped before the node that owns them.
    endpoint: Endpoint,
}

impl PlantPorts {
    /// Join `instance` as the iceoryx2 node `<instance>/<role>` and open the plant's ports,
    /// first removing what crashed processes left behind (a restarted plant must be able to
    /// publish again).
    pub fn open(instance: &str, role: &str) -> Result<Self> {
        let endpoint = Endpoint::new(instance, role)?;
        let cleaned = endpoint.cleanup_dead_nodes();
        if cleaned > 0 {
            tracing::warn!("cleaned up {cleaned} dead iceoryx2 node(s) left by crashed processes");
        }
        Ok(Self {
            state: endpoint.publisher::<JointState>(names::JOINT_STATE)?,
            command: endpoint.subscriber::<TorqueCommand>(names::TORQUE_COMMAND)?,
            timing: endpoint.publisher::<PlantTiming>(names::PLANT_TIMING)?,
            info: endpoint.publisher::<PlantInfo>(names::PLANT_INFO)?,
            endpoint,
        })
    }

    pub fn endpoint(&self) -> &Endpoint {
        &self.endpoint
    }
}
