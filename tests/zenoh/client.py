#!/usr/bin/env python3
"""An outside client of `armctl gateway` (docs/ZENOH.md), with eclipse-zenoh and armctl_wire only.

    client.py ENDPOINT HOST INSTANCE COUNT

connects to ENDPOINT (e.g. tcp/127.0.0.1:7447, multicast scouting off), looks for the gateway's
liveliness token armctl/<HOST>/<INSTANCE>, subscribes to armctl/<HOST>/<INSTANCE>/joint_state,
checks each sample's encoding (application/octet-stream with the wire type name as schema) and
attachment (32 bytes: b"ARMW", wire version u32, gateway seq, dropped, decimated u64, little
endian), decodes COUNT JointStates with bindings/python/armctl_wire.py and prints one JSON line
each. Then it prints {"token": "gone"} once the token disappears (the gateway stopped), or
exits 1 after 20 s. Every line is JSON; errors go to stderr with exit code 1.
"""

from __future__ import annotations

import ctypes
import json
import os
import struct
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "bindings", "python"))

import armctl_wire  # noqa: E402
import zenoh  # noqa: E402

ATTACHMENT = struct.Struct("<4sIQQQ")
TIMEOUT_S = 20.0


def fail(why: str) -> None:
    print(f"client.py: {why}", file=sys.stderr)
    sys.exit(1)


def out(v: dict) -> None:
    print(json.dumps(v), flush=True)


def main(endpoint: str, host: str, instance: str, count: int) -> None:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    token = f"armctl/{host}/{instance}"
    tokens = session.liveliness().declare_subscriber(f"armctl/*/{instance}", history=True)
    deadline = time.monotonic() + TIMEOUT_S
    while True:
        s = tokens.try_recv()
        if s is not None and s.kind == zenoh.SampleKind.PUT:
            out({"token": str(s.key_expr)})
            break
        if time.monotonic() > deadline:
            fail(f"no liveliness token armctl/*/{instance} within {TIMEOUT_S} s")
        time.sleep(0.01)

    key = f"{token}/{armctl_wire.names.JOINT_STATE}"
    expected_encoding = "application/octet-stream;" + armctl_wire.JointState.type_name()
    sub = session.declare_subscriber(key)
    got = 0
    deadline = time.monotonic() + TIMEOUT_S
    while got < count:
        s = sub.try_recv()
        if s is None:
            if time.monotonic() > deadline:
                fail(f"{got} of {count} samples on {key} within {TIMEOUT_S} s")
            time.sleep(0.001)
            continue
        if str(s.encoding) != expected_encoding:
            fail(f"{s.key_expr}: encoding {s.encoding}, expected {expected_encoding}")
        if s.attachment is None:
            fail(f"{s.key_expr}: no attachment")
        att = s.attachment.to_bytes()
        if len(att) != ATTACHMENT.size:
            fail(f"{s.key_expr}: attachment of {len(att)} bytes, expected {ATTACHMENT.size}")
        magic, version, gateway_seq, dropped, decimated = ATTACHMENT.unpack(att)
        if magic != b"ARMW":
            fail(f"{s.key_expr}: attachment magic {magic!r}")
        if version != armctl_wire.WIRE_VERSION:
            fail(f"{s.key_expr}: wire version {version}, armctl_wire speaks {armctl_wire.WIRE_VERSION}")
        payload = s.payload.to_bytes()
        if len(payload) != ctypes.sizeof(armctl_wire.JointState):
            fail(f"{s.key_expr}: {len(payload)} bytes, a JointState is {ctypes.sizeof(armctl_wire.JointState)}")
        js = armctl_wire.JointState.from_buffer_copy(payload)
        out(
            {
                "key": str(s.key_expr),
                "wire_version": version,
                "gateway_seq": gateway_seq,
                "dropped": dropped,
                "decimated": decimated,
                "seq": js.seq,
                "stamp_ns": js.stamp_ns,
                "dof": js.dof,
                "q": list(js.q)[: js.dof],
            }
        )
        got += 1
    sub.undeclare()

    deadline = time.monotonic() + TIMEOUT_S
    while True:
        s = tokens.try_recv()
        if s is not None and s.kind == zenoh.SampleKind.DELETE and str(s.key_expr) == token:
            out({"token": "gone"})
            break
        if time.monotonic() > deadline:
            fail(f"the liveliness token {token} stayed for {TIMEOUT_S} s")
        time.sleep(0.01)
    session.close()


if __name__ == "__main__":
    if len(sys.argv) != 5:
        fail(__doc__.strip().splitlines()[2].strip())
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
