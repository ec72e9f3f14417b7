//! PLACEHOLDER until GATEWAY's file lands (the lead takes GATEWAY's version): the signature of
//! interface 2 so that the remote tools compile; `new` always fails.

use crate::ZenohArgs;
use recording::{Interest, Msg, Presence, Source};
use records::InstanceInfo;

/// An instance's messages through a zenoh gateway on another host.
pub struct RemoteSource {
    _never: (),
}

impl RemoteSource {
    pub fn new(_args: &ZenohArgs, _instance: &str, _interest: Interest) -> anyhow::Result<Self> {
        Err(anyhow::anyhow!("remote source is not built yet"))
    }
}

impl Source for RemoteSource {
    fn attach(&mut self) -> anyhow::Result<()> {
        Ok(())
    }
    fn detach(&mut self) {}
    fn attached(&self) -> bool {
        false
    }
    fn drain(&mut self, _each: &mut dyn FnMut(Msg)) -> anyhow::Result<usize> {
        Ok(0)
    }
    fn presence(&mut self, _role: &str) -> Presence {
        Presence::Absent
    }
    fn info(&mut self) -> Option<InstanceInfo> {
        None
    }
    fn describe(&self) -> String {
        "zenoh (not built yet)".into()
    }
}
