//! Where the controller's messages go and come from. The node speaks iceoryx2 ([`Ipc`]); the
//! in-process engine ([`InProcess`]) runs the same controller with no IPC at all: it hands each
//! state to the controller and takes the command from the tick's return value, so the outputs go
//! nowhere and the inputs do not exist. One controller type, generic over this, so the tick,
//! guard and recorder are the same code on both paths.

use anyhow::Result;
use msgs::{ControllerEvent, ControllerStatus, JointState, LoopTiming, PlantInfo, PlantTiming, TorqueCommand};
use transport::ipc::{Pub, Sub};

/// One output stream.
pub trait Outlet<T> {
    fn send(&self, value: T) -> Result<usize>;
    fn notify(&self) -> Result<()>;
    fn send_and_notify(&self, value: T) -> Result<usize>;
}

macro_rules! ipc_outlet {
    ($($t:ty),*) => {$(
        impl Outlet<$t> for Pub<$t> {
            #[inline]
            fn send(&self, value: $t) -> Result<usize> {
                Pub::send(self, value)
            }
            #[inline]
            fn notify(&self) -> Result<()> {
                Pub::notify(self)
            }
            #[inline]
            fn send_and_notify(&self, value: $t) -> Result<usize> {
                Pub::send_and_notify(self, value)
            }
        }
    )*};
}
ipc_outlet!(TorqueCommand, ControllerStatus, LoopTiming, ControllerEvent);

/// An output no one reads (in process).
pub struct Discard;

impl<T> Outlet<T> for Discard {
    #[inline]
    fn send(&self, _: T) -> Result<usize> {
        Ok(0)
    }
    #[inline]
    fn notify(&self) -> Result<()> {
        Ok(())
    }
    #[inline]
    fn send_and_notify(&self, _: T) -> Result<usize> {
        Ok(0)
    }
}

/// The types of a controller's ports.
pub trait Wire {
    type Command: Outlet<TorqueCommand>;
    type Status: Outlet<ControllerStatus>;
    type Timing: Outlet<LoopTiming>;
    type Events: Outlet<ControllerEvent>;
    type State;
    type PlantTiming;
    type PlantInfo;
    type Control;
}

/// The node's ports: iceoryx2 services of one instance.
pub struct Ipc;

impl Wire for Ipc {
    type Command = Pub<TorqueCommand>;
    type Status = Pub<ControllerStatus>;
    type Timing = Pub<LoopTiming>;
    type Events = Pub<ControllerEvent>;
    type State = Sub<JointState>;
    type PlantTiming = Sub<PlantTiming>;
    type PlantInfo = Sub<PlantInfo>;
    type Control = transport::control::Server;
}

/// No ports: the in-process engine drives the controller by calls.
pub struct InProcess;

impl Wire for InProcess {
    type Command = Discard;
    type Status = Discard;
    type Timing = Discard;
    type Events = Discard;
    type State = ();
    type PlantTiming = ();
    type PlantInfo = ();
    type Control = ();
}
