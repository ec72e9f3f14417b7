#!/usr/bin/env python3
"""The armctl wire contract for Python: ctypes mirrors of the fixed-layout messages.

Mirrors `crates/msgs/src/lib.rs` (types, constants, flag bits) and `crates/msgs/src/names.rs`
(service names). Field names are exactly the Rust ones. iceoryx2 only checks a payload's type
name, size and alignment across languages, never its fields, so this file's layout is tested
against the compiler's table (`msgs::layout::all()`) by `tests/wire_python.rs`:

    python3 bindings/python/armctl_wire.py --layout-json

prints every type's size, alignment, iceoryx2 type name and each field's offset and size, plus
the constants, as JSON.

This module uses ctypes only: it imports without iceoryx2 installed. Each structure has a
classmethod `type_name()`, which the iceoryx2 Python bindings (0.10) read to announce the
payload's type name, so `node.service_builder(name).publish_subscribe(JointState)` opens the
same service as the Rust processes.

Rules (see the Rust crate docs): joint vectors are MAX_DOF long, only the first `dof` entries
are meaningful and the rest are zero; stamp_ns is CLOCK_MONOTONIC ns in real time and simulated
time since the start of the run in lockstep; seq starts at 0 and increases by one per message
(a reader may see gaps); a plant restart is a JointState seq of 0 after a higher one, with a
stamp not older than the last; any other seq that does not increase is rejected. docs/WIRE.md is
the one description of timing, cadence and checks; these comments only summarise it.
"""

from __future__ import annotations

import ctypes
import json
import math
import re
import sys
from typing import Any

# Version of the contract; bumped on any layout or semantic change (msgs::WIRE_VERSION).
WIRE_VERSION = 3
# Largest number of joints any message carries.
MAX_DOF = 7
# Largest number of parameter estimates ControllerStatus carries: 10 inertial parameters per body
# plus viscous and Coulomb friction per joint.
MAX_PARAMS = (10 + 2) * MAX_DOF
# PlantInfo (then PlantTiming) after every this many states, at start, with every lockstep
# retransmit, and never more than ANNOUNCE_MAX_INTERVAL_NS apart.
ANNOUNCE_EVERY_STATES = 20
ANNOUNCE_MAX_INTERVAL_NS = 500_000_000
# Real time: a JointState stamped more than this ahead of the receiver's CLOCK_MONOTONIC is rejected.
MAX_STAMP_AHEAD_NS = 1_000_000
# The controller's default tick phase after each state's stamp (timer clock): a real-time plant's
# state must be visible well within it, or the controller's tick is stale.
DEFAULT_PHASE_AFTER_STATE_NS = 250_000


class state_flags:  # noqa: N801 (mirrors the Rust module name)
    """`JointState.flags` bits."""

    HAS_MEASURED_TORQUE = 1 << 0
    COMMAND_TIMEOUT = 1 << 1
    TORQUE_SATURATED = 1 << 2
    LOCKSTEP = 1 << 3
    END_OF_RUN = 1 << 4


class command_flags:  # noqa: N801
    """`TorqueCommand.flags` bits, set by the controller; a plant applies a command whatever they are."""

    SAFE = 1 << 0  # the controller's safe action (it is in its safe state)
    FINAL = 1 << 1  # the controller ends its run: the watchdog timeout after it is the expected end


class status_flags:  # noqa: N801
    """`ControllerStatus.flags` bits."""

    STALE_STATE = 1 << 0
    LOCKSTEP = 1 << 1
    FINISHED = 1 << 2
    SAFE_STATE = 1 << 3
    TORQUE_CLIPPED = 1 << 4


class event_kind:  # noqa: N801
    """`ControllerEvent.kind` values (docs/WIRE.md, "Event kinds", gives code, value, threshold)."""

    SAFE = 1
    RESUMED = 2
    REJECTED = 3
    PLANT_RESTARTED = 4
    PLANT_CHANGED = 5
    PLANT_INVALID = 6
    PLANT_RESTORED = 7
    LAW_FAULT = 8


class names:  # noqa: N801
    """Service names (msgs::names); full names are `armctl/<instance>/<service>`."""

    JOINT_STATE = "joint_state"
    TORQUE_COMMAND = "torque_command"
    CONTROLLER_STATUS = "controller_status"
    LOOP_TIMING = "loop_timing"
    PLANT_INFO = "plant_info"
    PLANT_TIMING = "plant_timing"
    EVENTS = "events"
    # Request-response: ControlRequest -> ControlResponse (docs/WIRE.md, "Control service").
    CONTROL = "control"
    # Suffix of the event service that signals new samples on a pub/sub service.
    EVENT_SUFFIX = "/event"
    MAX_INSTANCE_LEN = 64


# Module-level aliases, as in Rust (`msgs::names::EVENT_SUFFIX`).
EVENT_SUFFIX = names.EVENT_SUFFIX
MAX_INSTANCE_LEN = names.MAX_INSTANCE_LEN

# QoS every process uses (crates/transport/src/ipc.rs): whoever creates a service fixes it.
QOS_MAX_PUBLISHERS = 1
QOS_MAX_SUBSCRIBERS = 8
# The queue every subscriber asks for (readers take the newest sample) ...
QOS_SUBSCRIBER_BUFFER_SIZE = 4
# ... and what a service allows (room for a recorder's deep queue), per service; a service an
# older bridge created with 4 still works (transport::ipc::max_buffer).
QOS_SUBSCRIBER_MAX_BUFFER_SIZE = 256


def qos_subscriber_max_buffer_size(service: str) -> int:
    if service in (names.JOINT_STATE, names.TORQUE_COMMAND):
        return 16 * QOS_SUBSCRIBER_MAX_BUFFER_SIZE
    if service in (names.CONTROLLER_STATUS, names.LOOP_TIMING):
        return 4 * QOS_SUBSCRIBER_MAX_BUFFER_SIZE
    return QOS_SUBSCRIBER_MAX_BUFFER_SIZE

QOS_HISTORY_SIZE = 0
QOS_SAFE_OVERFLOW = True


def service(instance: str, name: str) -> str:
    """Full service name `armctl/<instance>/<name>`."""
    return f"armctl/{instance}/{name}"


_INSTANCE_RE = re.compile(r"[A-Za-z0-9_.\-]+")


def validate_instance(instance: str) -> None:
    """Instance names are path segments: ASCII letters, digits, '-', '_', '.', 1..=64 characters,
    not starting with '.'. Raises ValueError otherwise (same rule as msgs::names)."""
    ok = (
        0 < len(instance) <= MAX_INSTANCE_LEN
        and instance.isascii()
        and _INSTANCE_RE.fullmatch(instance) is not None
        and not instance.startswith(".")
    )
    if not ok:
        raise ValueError(
            f"invalid instance name {instance!r}: use 1 to {MAX_INSTANCE_LEN} ASCII letters, digits, "
            "'-', '_' or '.', not starting with '.'"
        )


F64xDOF = ctypes.c_double * MAX_DOF


class _Wire(ctypes.Structure):
    """Base of the wire types: native byte order and alignment, like `#[repr(C)]`."""

    _TYPE_NAME = ""

    @classmethod
    def type_name(cls) -> str:
        """The iceoryx2 type name the Rust side announces (`#[type_name(...)]`)."""
        return cls._TYPE_NAME

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name, _ in self._fields_:
            v = getattr(self, name)
            if isinstance(v, _Wire):
                out[name] = v.as_dict()
            elif isinstance(v, ctypes.Array):
                out[name] = list(v)
            else:
                out[name] = v
        return out


class JointState(_Wire):
    """Measured joint state, published by the plant (simulator or bridge)."""

    _TYPE_NAME = "armctl::JointState"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("dof", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("q", F64xDOF),
        ("qd", F64xDOF),
        ("tau_measured", F64xDOF),
    ]


class TorqueCommand(_Wire):
    """Joint torque command, published by the controller in answer to one JointState."""

    _TYPE_NAME = "armctl::TorqueCommand"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("state_seq", ctypes.c_uint64),
        ("state_stamp_ns", ctypes.c_uint64),
        ("dof", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("tau", F64xDOF),
    ]


class PlantInfo(_Wire):
    """What a plant is (the handshake) and its limits, re-announced with every PlantTiming.

    Limits: +inf (-inf for q_min) = none; entries past `dof` are 0 (see `unlimited`)."""

    _TYPE_NAME = "armctl::PlantInfo"
    _fields_ = [
        ("wire_version", ctypes.c_uint32),
        ("dof", ctypes.c_uint32),
        ("rate_hz", ctypes.c_double),
        ("model", ctypes.c_uint8 * 32),
        ("command_timeout_ns", ctypes.c_uint64),
        ("lockstep", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
        ("tau_max", F64xDOF),  # |tau_i| the plant applies at most (saturates), N m
        ("qd_max", F64xDOF),  # |qd_i| limit, rad/s
        ("q_min", F64xDOF),  # position limits, rad
        ("q_max", F64xDOF),
    ]

    def set_no_limits(self) -> None:
        """No limits on the first `dof` joints (+inf, -inf), zero padding past them."""
        for i in range(MAX_DOF):
            inside = i < self.dof
            self.tau_max[i] = self.qd_max[i] = self.q_max[i] = math.inf if inside else 0.0
            self.q_min[i] = -math.inf if inside else 0.0

    def model_name(self) -> str:
        raw = bytes(self.model)
        return raw.split(b"\0", 1)[0].decode("ascii", "replace")


def name32(s: str) -> Any:
    """A NUL-padded 32-byte name (at most 31 characters kept), as msgs::name32."""
    raw = s.encode("ascii")[:31]
    return (ctypes.c_uint8 * 32)(*raw)


class LatencySummary(_Wire):
    """Distribution of one per-tick quantity since the start of the run, ns."""

    _TYPE_NAME = "armctl::LatencySummary"
    _fields_ = [
        ("count", ctypes.c_uint64),
        ("p50_ns", ctypes.c_uint64),
        ("p90_ns", ctypes.c_uint64),
        ("p99_ns", ctypes.c_uint64),
        ("p999_ns", ctypes.c_uint64),
        ("p9999_ns", ctypes.c_uint64),
        ("max_ns", ctypes.c_uint64),
        ("mean_ns", ctypes.c_double),
    ]


class PlantTiming(_Wire):
    """The plant's view of the loop, published at a low rate."""

    _TYPE_NAME = "armctl::PlantTiming"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("states", ctypes.c_uint64),
        ("commands", ctypes.c_uint64),
        ("rejected_commands", ctypes.c_uint64),
        ("timeout_periods", ctypes.c_uint64),
        ("sensor_to_command", LatencySummary),
        ("sensor_to_actuation", LatencySummary),
        ("lateness", LatencySummary),
    ]


class ControllerStatus(_Wire):
    """Controller state at a lower rate: estimates and errors."""

    _TYPE_NAME = "armctl::ControllerStatus"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("t", ctypes.c_double),
        ("law_id", ctypes.c_uint32),
        ("dof", ctypes.c_uint32),
        ("n_estimates", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("safe_reason", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
        ("theta_hat", ctypes.c_double * MAX_PARAMS),
        ("q_err", F64xDOF),
        ("s", F64xDOF),
        ("tau", F64xDOF),
    ]


class LoopTiming(_Wire):
    """Loop timing of the controller since the start of the run."""

    _TYPE_NAME = "armctl::LoopTiming"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("period_ns", ctypes.c_uint64),
        ("ticks", ctypes.c_uint64),
        ("missed_ticks", ctypes.c_uint64),
        ("stale_ticks", ctypes.c_uint64),
        ("lateness", LatencySummary),
        ("compute", LatencySummary),
        ("state_age", LatencySummary),
        ("period", LatencySummary),
        ("lockstep", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
    ]


class ControllerEvent(_Wire):
    """One event of the controller's guard (safe state, resume, rejected state, plant changes)."""

    _TYPE_NAME = "armctl::ControllerEvent"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("t", ctypes.c_double),
        ("kind", ctypes.c_uint32),
        ("code", ctypes.c_uint32),
        ("state_seq", ctypes.c_uint64),
        ("value", ctypes.c_double),
        ("threshold", ctypes.c_double),
        ("dropped", ctypes.c_uint64),
    ]


class control_command:  # noqa: N801
    """`ControlRequest.command` values."""

    STOP = 1
    RESUME = 2
    QUERY = 3


class control_origin:  # noqa: N801
    """`ControlRequest.origin` values."""

    LOCAL = 1
    REMOTE = 2


# Length of ControlRequest.reason; ControlResponse.message is twice as long.
CONTROL_TEXT_LEN = 64


class ControlRequest(_Wire):
    """A supervisor's request on the `control` request-response service."""

    _TYPE_NAME = "armctl::ControlRequest"
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("command", ctypes.c_uint32),
        ("origin", ctypes.c_uint32),
        ("reason", ctypes.c_uint8 * CONTROL_TEXT_LEN),
    ]


class ControlResponse(_Wire):
    """The controller's answer to a ControlRequest: what it did and its state after it."""

    _TYPE_NAME = "armctl::ControlResponse"
    _fields_ = [
        ("stamp_ns", ctypes.c_uint64),
        ("t", ctypes.c_double),
        ("command", ctypes.c_uint32),
        ("accepted", ctypes.c_uint32),
        ("safe", ctypes.c_uint32),
        ("safe_reason", ctypes.c_uint32),
        ("message", ctypes.c_uint8 * (2 * CONTROL_TEXT_LEN)),
    ]


# Every wire type, in the order of msgs::layout::all().
ALL_TYPES: list[type[_Wire]] = [
    JointState,
    TorqueCommand,
    PlantInfo,
    LatencySummary,
    PlantTiming,
    ControllerStatus,
    LoopTiming,
    ControllerEvent,
    ControlRequest,
    ControlResponse,
]

_ELEM_NAMES = {
    ctypes.c_uint8: "u8",
    ctypes.c_uint32: "u32",
    ctypes.c_uint64: "u64",
    ctypes.c_double: "f64",
}


def _elem(ctype: Any) -> tuple[str, int]:
    """(element type name, array length) of a field's ctypes type."""
    length = 1
    if issubclass(ctype, ctypes.Array):
        length = ctype._length_
        ctype = ctype._type_
    if ctype in _ELEM_NAMES:
        return _ELEM_NAMES[ctype], length
    if isinstance(ctype, type) and issubclass(ctype, _Wire):
        return ctype.__name__, length
    raise TypeError(f"unexpected field type {ctype!r}")


def layout() -> dict[str, Any]:
    """The byte layout of every type, as ctypes laid it out, and the contract's constants."""
    types = []
    for t in ALL_TYPES:
        fields = []
        for name, ctype in t._fields_:
            desc = getattr(t, name)
            elem, length = _elem(ctype)
            fields.append({"name": name, "offset": desc.offset, "size": desc.size, "elem": elem, "len": length})
        types.append(
            {
                "name": t.__name__,
                "type_name": t.type_name(),
                "size": ctypes.sizeof(t),
                "align": ctypes.alignment(t),
                "fields": fields,
            }
        )
    flags = lambda cls: {k: v for k, v in vars(cls).items() if k.isupper()}  # noqa: E731
    return {
        "types": types,
        "constants": {
            "WIRE_VERSION": WIRE_VERSION,
            "MAX_DOF": MAX_DOF,
            "MAX_PARAMS": MAX_PARAMS,
            "MAX_INSTANCE_LEN": MAX_INSTANCE_LEN,
            "ANNOUNCE_EVERY_STATES": ANNOUNCE_EVERY_STATES,
            "ANNOUNCE_MAX_INTERVAL_NS": ANNOUNCE_MAX_INTERVAL_NS,
            "MAX_STAMP_AHEAD_NS": MAX_STAMP_AHEAD_NS,
            "DEFAULT_PHASE_AFTER_STATE_NS": DEFAULT_PHASE_AFTER_STATE_NS,
        },
        "state_flags": flags(state_flags),
        "command_flags": flags(command_flags),
        "status_flags": flags(status_flags),
        "event_kind": flags(event_kind),
        "names": {k: v for k, v in vars(names).items() if k.isupper() and isinstance(v, str)},
        # Full names for one example instance, so the test checks service() too.
        "example_service": service("x-1", names.JOINT_STATE),
        "example_event": service("x-1", names.JOINT_STATE) + EVENT_SUFFIX,
    }


def _validate_cli(instances: list[str]) -> dict[str, bool]:
    out = {}
    for i in instances:
        try:
            validate_instance(i)
            out[i] = True
        except ValueError:
            out[i] = False
    return out


def main(argv: list[str]) -> int:
    if argv[1:2] == ["--layout-json"]:
        print(json.dumps(layout(), indent=2))
        return 0
    if argv[1:2] == ["--validate-instances"]:
        # One JSON object {name: accepted}, for tests comparing with msgs::names.
        print(json.dumps(_validate_cli(argv[2:])))
        return 0
    print(f"usage: {argv[0]} --layout-json | --validate-instances NAME...", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
