#!/usr/bin/env python3
"""A plant bridge in Python: the 1-DOF link (model "link1") speaking the armctl wire contract.

It takes the place of plant-sim-node: the unchanged controller-node controls it. The dynamics

    I q'' + F q' + m g d sin q = tau,    theta = (I, F, mgd),

are integrated with classical RK4 (plant.substeps steps per period), with the arithmetic in the
same order as arm_core's integrator, so a lockstep run reproduces plant-sim-node.

Usage (see README.md):
    link1_bridge.py --config config/pendulum_slotine_li.toml --instance NAME [--lockstep] [--duration S]

What it does, as crates/plant-sim-node/src/run.rs:
- publishes JointState (seq from 0, stamp_ns = CLOCK_MONOTONIC in real time, n * period in
  lockstep), flags HAS_MEASURED_TORQUE (tau_measured = applied torque), COMMAND_TIMEOUT while
  the watchdog is engaged or before the first command (brakes hold q0), TORQUE_SATURATED;
- checks every command (DOF, unused entries zero, finite, answers a published state not older
  than plant.max_command_age_ms) and counts rejections without applying them;
- watchdog: no valid command for plant.command_timeout_ms -> the watchdog torque (zero, hold
  the last one, or damping) and COMMAND_TIMEOUT; commands rejoin when they return;
- a command flagged FINAL (the controller ends its run), then the timeout: brakes on again,
  logged as the normal end, not as a watchdog engagement;
- PlantInfo (with the torque limit plant.torque_limit as tau_max) at start, then with a
  PlantTiming after every 20 states and at least every 0.5 s (docs/WIRE.md, "Handshake").

Real time: absolute CLOCK_MONOTONIC deadlines slept with clock_nanosleep(TIMER_ABSTIME) through
ctypes; lateness and missed periods are measured and reported, never hidden.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import gc
import math
import os
import signal
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bindings" / "python"))

import armctl_wire as w  # noqa: E402

try:
    import iceoryx2 as iox2  # noqa: E402
except ImportError as e:  # pragma: no cover - depends on the environment
    sys.exit(f"link1_bridge: cannot import iceoryx2 ({e}); pip install -r bridges/python/requirements.txt")

PROG = "link1_bridge"
DOF = 1
MODEL = "link1"
# The Rust side pins iceoryx2 = "=0.10.0"; another version fails with VersionMismatch.
IOX2_VERSION = "0.10.0"
TIMING_EVERY = w.ANNOUNCE_EVERY_STATES  # states between PlantInfo / PlantTiming (50 Hz at 1 kHz)
# Course values of source 001 (arm_core::model::Link1::course), used when plant.theta is absent.
COURSE_THETA = (0.3, 0.1, 2.943)


def iox2_version() -> str:
    try:
        from importlib.metadata import version

        return version("iceoryx2")
    except Exception:
        return "?"


def log(msg: str) -> None:
    print(f"[{PROG}] {msg}", file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# Clock: CLOCK_MONOTONIC ns and an absolute-deadline sleep.

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1
EINTR = 4


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
_libc.clock_nanosleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p]
_libc.clock_nanosleep.restype = ctypes.c_int


PR_SET_TIMERSLACK = 29


def set_timer_slack_ns(ns: int) -> bool:
    """The kernel delays timer wake-ups by the thread's slack (50 us by default) to batch them;
    the Rust nodes set it to 1 ns, and so does the bridge in real time."""
    return _libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0) == 0


def now_ns() -> int:
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def sleep_until(deadline_ns: int, stop: Callable[[], bool]) -> None:
    """clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME): no drift from relative sleeps. A signal
    interrupts it (EINTR); the sleep resumes unless a stop was requested."""
    ts = _Timespec(deadline_ns // 1_000_000_000, deadline_ns % 1_000_000_000)
    while True:
        rc = _libc.clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None)
        if rc != EINTR or stop():
            return


# ---------------------------------------------------------------------------------------------
# Statistics: a log-linear histogram (16 sub-buckets per power of two, <= 6.25 % error).


class Histogram:
    SUB = 16

    def __init__(self) -> None:
        self.buckets = [0] * (64 * self.SUB)
        self.count = 0
        self.total = 0
        self.max = 0

    def _index(self, v: int) -> int:
        if v < self.SUB:
            return v
        e = v.bit_length() - 5  # keep the top 5 bits: 16..31
        return (e + 1) * self.SUB + ((v >> e) - self.SUB)

    def _upper(self, i: int) -> int:
        if i < self.SUB:
            return i
        e = i // self.SUB - 1
        return ((i % self.SUB + self.SUB + 1) << e) - 1

    def record(self, v: int) -> None:
        v = max(0, int(v))
        self.buckets[self._index(v)] += 1
        self.count += 1
        self.total += v
        self.max = max(self.max, v)

    def percentiles(self, qs: tuple[float, ...]) -> list[int]:
        """Upper bucket edge at each quantile (clamped to the exact max)."""
        if self.count == 0:
            return [0 for _ in qs]
        ranks = [max(1, math.ceil(q * self.count)) for q in qs]
        out = [0] * len(qs)
        k, seen = 0, 0
        for i, n in enumerate(self.buckets):
            if n == 0:
                continue
            seen += n
            while k < len(ranks) and seen >= ranks[k]:
                out[k] = min(self._upper(i), self.max)
                k += 1
            if k == len(ranks):
                break
        return out

    def summary(self) -> w.LatencySummary:
        p = self.percentiles((0.5, 0.9, 0.99, 0.999, 0.9999))
        return w.LatencySummary(
            count=self.count,
            p50_ns=p[0],
            p90_ns=p[1],
            p99_ns=p[2],
            p999_ns=p[3],
            p9999_ns=p[4],
            max_ns=self.max,
            mean_ns=self.total / self.count if self.count else 0.0,
        )

    def line(self) -> str:
        p50, p99 = self.percentiles((0.5, 0.99))
        return f"p50 {p50 / 1e3:.1f} us, p99 {p99 / 1e3:.1f} us, max {self.max / 1e3:.1f} us (n = {self.count})"


# ---------------------------------------------------------------------------------------------
# The scenario: the plant's truth, from the same TOML file the controller reads.


@dataclass
class PlantConfig:
    rate_hz: float
    duration_s: float
    inertia: float
    friction: float
    mgd: float
    q0: float
    qd0: float
    substeps: int
    torque_limit: float
    command_timeout_s: float
    max_command_age_s: float
    watchdog: str  # "zero" | "hold" | "damping"
    watchdog_damping: float

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)


def _one(v: Any, key: str, default: float, allow_inf: bool = False) -> float:
    """A per-joint value for our single joint: a number or a one-element list (finite unless
    `allow_inf`: an unlimited torque)."""
    if v is None:
        return default
    if isinstance(v, list):
        if len(v) != DOF:
            raise ValueError(f"{key} needs {DOF} entry (one per joint), got {len(v)}")
        v = v[0]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) or allow_inf and v == math.inf):
        raise ValueError(f"{key} must be a finite number, got {v!r}")
    return float(v)


def _timeout_ms(v: Any, key: str, default: float, rate_hz: float, max_ms: float) -> float:
    """A watchdog time in ms, bounded as scenario::timeout_ms bounds it (one period to `max_ms`)."""
    ms = default if v is None else float(v)
    period_ms = 1e3 / rate_hz
    if not (period_ms <= ms <= max_ms):
        raise ValueError(f"{key} = {ms} ms is outside [{period_ms} ms, {max_ms} ms]")
    return ms / 1e3


def load_config(path: Path) -> PlantConfig:
    with open(path, "rb") as f:
        raw = tomllib.load(f)
    arm = raw.get("arm", {}).get("model")
    if arm != MODEL:
        raise ValueError(f"{path}: arm.model is {arm!r}; this bridge simulates only {MODEL!r}")
    cond = raw.get("conditions", {})
    if any(k in cond for k in ("disturbance", "parameter_change")) or any(
        float(cond.get(k, 0.0)) > 0.0 for k in ("noise_q_std", "noise_qd_std")
    ):
        raise ValueError(
            f"{path}: [conditions] (noise, disturbances, parameter changes) are not modelled by this bridge"
        )
    run = raw.get("run", {})
    rate_hz = float(run.get("rate_hz", 1000.0))
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"run.rate_hz must be > 0, got {rate_hz}")
    p = raw.get("plant", {})
    theta = p.get("theta")
    if theta is None:
        inertia, friction, mgd = COURSE_THETA
    else:
        missing = [k for k in ("I", "F", "mgd") if k not in theta]
        unknown = [k for k in theta if k not in ("I", "F", "mgd")]
        if missing or unknown:
            raise ValueError(f"plant.theta: missing {missing}, unknown {unknown} (expected I, F, mgd)")
        inertia, friction, mgd = float(theta["I"]), float(theta["F"]), float(theta["mgd"])
    if not (inertia > 0 and friction >= 0 and math.isfinite(mgd)):
        raise ValueError(f"plant.theta: need I > 0, F >= 0, finite mgd; got {theta}")
    substeps = int(p.get("substeps", 4))
    if not 1 <= substeps <= 1000:
        raise ValueError(f"plant.substeps must be in 1..=1000, got {substeps}")
    watchdog = p.get("watchdog", "zero")
    if watchdog not in ("zero", "hold", "damping"):
        raise ValueError(f'plant.watchdog: expected "zero", "hold" or "damping", got {watchdog!r}')
    return PlantConfig(
        rate_hz=rate_hz,
        duration_s=float(run.get("duration_s", 10.0)),
        inertia=inertia,
        friction=friction,
        mgd=mgd,
        q0=_one(p.get("q0"), "plant.q0", 0.0),
        qd0=_one(p.get("qd0"), "plant.qd0", 0.0),
        substeps=substeps,
        torque_limit=_one(p.get("torque_limit"), "plant.torque_limit", math.inf, allow_inf=True),
        # The Rust parser's bounds: scenario::MAX_TIMEOUT_MS and MAX_COMMAND_AGE_MS.
        command_timeout_s=_timeout_ms(p.get("command_timeout_ms"), "plant.command_timeout_ms", 5.0, rate_hz, 60_000.0),
        max_command_age_s=_timeout_ms(
            p.get("max_command_age_ms"), "plant.max_command_age_ms", 100.0, rate_hz, 1_000.0
        ),
        watchdog=watchdog,
        watchdog_damping=_one(p.get("watchdog_damping"), "plant.watchdog_damping", 2.0),
    )


# ---------------------------------------------------------------------------------------------
# The link's dynamics.


class Link1:
    """I q'' + F q' + mgd sin q = tau, integrated with RK4 (same operation order as arm_core)."""

    def __init__(self, c: PlantConfig) -> None:
        self.inertia, self.friction, self.mgd = c.inertia, c.friction, c.mgd
        self.sqrt_i = math.sqrt(c.inertia)  # M = L L^T with L = sqrt(I), as the Cholesky solve
        self.limit = c.torque_limit
        self.q, self.qd = c.q0, c.qd0

    def saturate(self, tau: float) -> tuple[float, bool]:
        if tau > self.limit or tau < -self.limit:
            return min(max(tau, -self.limit), self.limit), True
        return tau, False

    def _acc(self, q: float, qd: float, tau: float) -> float:
        rhs = tau - self.friction * qd - self.mgd * math.sin(q)
        return rhs / self.sqrt_i / self.sqrt_i

    def step(self, tau: float, dt: float, substeps: int) -> tuple[float, bool]:
        """Advance by dt with tau held (zero-order hold) in `substeps` RK4 steps; returns the
        applied (saturated) torque and whether it was clipped."""
        applied, saturated = self.saturate(tau)
        h = dt / float(max(substeps, 1))
        q, qd, acc = self.q, self.qd, self._acc
        for _ in range(max(substeps, 1)):
            k1v = qd
            k1a = acc(q, qd, applied)
            k2v = qd + k1a * (h / 2.0)
            k2a = acc(q + k1v * (h / 2.0), k2v, applied)
            k3v = qd + k2a * (h / 2.0)
            k3a = acc(q + k2v * (h / 2.0), k3v, applied)
            k4v = qd + k3a * h
            k4a = acc(q + k3v * h, k4v, applied)
            q, qd = (
                q + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0),
                qd + (k1a + k2a * 2.0 + k3a * 2.0 + k4a) * (h / 6.0),
            )
        if not (math.isfinite(q) and math.isfinite(qd)):
            raise RuntimeError(f"plant state diverged (non-finite q or q') under tau = {applied}")
        self.q, self.qd = q, qd
        return applied, saturated


# ---------------------------------------------------------------------------------------------
# iceoryx2: the services of one run, with the QoS of crates/transport/src/ipc.rs.


class Io:
    def __init__(self, instance: str) -> None:
        iox2.set_log_level(iox2.LogLevel.Warn)
        self.instance = instance
        # The built-in defaults, as every Rust process (no config-file lookup).
        self.config = iox2.config.default()
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(f"{instance}/plant"))
            .config(self.config)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        self.node.try_cleanup_dead_nodes()
        self.ports: list[Any] = []
        try:
            self.state_pub, self.state_ev = self._publisher(w.names.JOINT_STATE, w.JointState)
            self.cmd_sub, self.cmd_ev = self._subscriber(w.names.TORQUE_COMMAND, w.TorqueCommand)
            self.timing_pub, self.timing_ev = self._publisher(w.names.PLANT_TIMING, w.PlantTiming)
            self.info_pub, self.info_ev = self._publisher(w.names.PLANT_INFO, w.PlantInfo)
        except Exception:
            # A port failed (e.g. another plant on the instance): release those already made.
            self.close()
            raise

    def _pubsub(self, name: str, t: type) -> Any:
        return (
            self.node.service_builder(iox2.ServiceName.new(w.service(self.instance, name)))
            .publish_subscribe(t)
            .max_publishers(w.QOS_MAX_PUBLISHERS)
            .max_subscribers(w.QOS_MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(w.qos_subscriber_max_buffer_size(name))
            .history_size(w.QOS_HISTORY_SIZE)
            .enable_safe_overflow(w.QOS_SAFE_OVERFLOW)
            .open_or_create()
        )

    def _event(self, name: str) -> Any:
        full = w.service(self.instance, name) + w.EVENT_SUFFIX
        return self.node.service_builder(iox2.ServiceName.new(full)).event().open_or_create()

    def _publisher(self, name: str, t: type) -> tuple[Any, Any]:
        try:
            pub = self._pubsub(name, t).publisher_builder().create()
        except Exception as e:
            raise RuntimeError(
                f"cannot publish on {w.service(self.instance, name)}: {e!r} "
                "(is another plant already publishing on this instance?)"
            ) from e
        ev = self._event(name).notifier_builder().create()
        self.ports += [pub, ev]
        return pub, ev

    def _subscriber(self, name: str, t: type) -> tuple[Any, Any]:
        sub = self._pubsub(name, t).subscriber_builder().buffer_size(w.QOS_SUBSCRIBER_BUFFER_SIZE).create()
        ev = self._event(name).listener_builder().create()
        self.ports += [sub, ev]
        return sub, ev

    @staticmethod
    def send(pub: Any, notifier: Any, msg: Any, notify: bool = True) -> None:
        pub.send_copy(msg)
        if notify:
            notifier.notify()

    def commands(self) -> list[w.TorqueCommand]:
        """Every queued command, oldest first (copied out; samples are released at once)."""
        out = []
        while True:
            sample = self.cmd_sub.receive()
            if sample is None:
                return out
            out.append(w.TorqueCommand.from_buffer_copy(sample.payload().contents))
            sample.delete()

    def wait_command(self, timeout_ns: int) -> None:
        """Block until the controller notifies or the timeout passes (may wake spuriously)."""
        if self.cmd_sub.has_samples():
            return
        self.cmd_ev.timed_wait(iox2.Duration.from_nanos(max(timeout_ns, 1)))

    def close(self) -> None:
        """Release every port, then the node, so no shared memory stays behind."""
        for p in reversed(self.ports):
            try:
                p.delete()
            except Exception as e:  # keep releasing the others
                log(f"releasing a port failed: {e!r}")
        self.ports.clear()
        for attr in ("state_pub", "state_ev", "cmd_sub", "cmd_ev", "timing_pub", "timing_ev", "info_pub", "info_ev"):
            setattr(self, attr, None)
        del self.node
        gc.collect()


# ---------------------------------------------------------------------------------------------
# The plant loops.

REJECT_TEXT = {
    "dof": "wrong DOF",
    "nonfinite": "non-finite torque",
    "future": "answers a state not yet published",
    "old": "answers a state older than plant.max_command_age_ms",
}


class Plant:
    def __init__(self, c: PlantConfig, io: Io, lockstep: bool, stop: Callable[[], bool]) -> None:
        self.c, self.io, self.lockstep, self.stop = c, io, lockstep, stop
        self.link = Link1(c)
        self.max_command_age_ns = int(c.max_command_age_s * 1e9)
        self.timeout_ns = int(c.command_timeout_s * 1e9)
        self.last_state = (0, 0)  # seq, stamp of the last state published
        self.logged: set[str] = set()
        self.states = self.commands = self.rejected = self.timeout_periods = 0
        self.retransmits = self.watchdog_engaged = self.missed = self.saturated_steps = 0
        self.s2c, self.s2a, self.lateness = Histogram(), Histogram(), Histogram()
        self.compute = Histogram()  # real time: wake-up -> state published (Python's own cost)
        self.info = w.PlantInfo(
            wire_version=w.WIRE_VERSION,
            dof=DOF,
            rate_hz=c.rate_hz,
            model=w.name32(MODEL),
            command_timeout_ns=int(c.command_timeout_s * 1e9),
            lockstep=1 if lockstep else 0,
            _reserved=0,
        )
        # The simulated link saturates at plant.torque_limit (+inf: none) and knows no velocity
        # or position limits.
        self.info.set_no_limits()
        self.info.tau_max[0] = c.torque_limit

    # -- contract checks -------------------------------------------------------------------

    def check(self, c: w.TorqueCommand) -> Optional[str]:
        if c.dof != DOF or any(c.tau[i] != 0.0 for i in range(DOF, w.MAX_DOF)):
            return "dof"
        if not all(math.isfinite(c.tau[i]) for i in range(DOF)):
            return "nonfinite"
        seq, stamp = self.last_state
        if c.state_seq > seq or c.state_stamp_ns > stamp:
            return "future"
        if stamp - c.state_stamp_ns > self.max_command_age_ns:
            return "old"
        return None

    def reject(self, why: str, c: w.TorqueCommand) -> None:
        self.rejected += 1
        if why not in self.logged:
            self.logged.add(why)
            log(
                f"rejected command seq {c.seq} (state {c.state_seq}): {REJECT_TEXT[why]}; "
                "further rejections of this kind are counted only"
            )

    def watchdog_torque(self, last: float) -> float:
        if self.c.watchdog == "hold":
            return last
        if self.c.watchdog == "damping":
            return -self.c.watchdog_damping * self.link.qd
        return 0.0

    # -- publishing ------------------------------------------------------------------------

    def publish_state(self, seq: int, stamp_ns: int, flags: int, applied: float) -> w.JointState:
        s = w.JointState()
        s.seq, s.stamp_ns, s.dof = seq, stamp_ns, DOF
        s.flags = flags | w.state_flags.HAS_MEASURED_TORQUE
        s.q[0], s.qd[0], s.tau_measured[0] = self.link.q, self.link.qd, applied
        self.last_state = (seq, stamp_ns)
        self.io.send(self.io.state_pub, self.io.state_ev, s)  # notified: a controller may block on it
        self.states += 1
        return s

    def publish_timing(self, seq: int) -> None:
        self.io.send(self.io.info_pub, self.io.info_ev, self.info, notify=False)
        t = w.PlantTiming(
            seq=seq,
            stamp_ns=now_ns(),
            states=self.states,
            commands=self.commands,
            rejected_commands=self.rejected,
            timeout_periods=self.timeout_periods,
            sensor_to_command=self.s2c.summary(),
            sensor_to_actuation=self.s2a.summary(),
            lateness=self.lateness.summary(),
        )
        self.io.send(self.io.timing_pub, self.io.timing_ev, t, notify=False)

    # -- lockstep ----------------------------------------------------------------------------

    def run_lockstep(self, ticks: int, peer_timeout_s: float) -> None:
        """State n -> wait for the command answering n -> integrate one period -> state n+1.
        The same state is re-sent every 100 ms without an answer (a late controller missed it)."""
        period_ns = self.c.period_ns
        applied, saturated = 0.0, False
        wait_ns = 20_000_000
        self.io.send(self.io.info_pub, self.io.info_ev, self.info)
        for n in range(ticks + 1):
            flags = w.state_flags.LOCKSTEP
            if saturated:
                flags |= w.state_flags.TORQUE_SATURATED
            if n == ticks:
                flags |= w.state_flags.END_OF_RUN
            state = self.publish_state(n, n * period_ns, flags, applied)
            sent = now_ns()
            waited_ns, last_resend = 0, 0
            tau: Optional[float] = None
            while tau is None:
                answer = None
                for c in self.io.commands():
                    if c.state_seq == n:
                        answer = c
                    elif c.state_seq > n:
                        # Answers a state not published yet: rejected and counted (WIRE.md).
                        self.reject("future", c)
                if answer is not None:
                    why = self.check(answer)
                    if why is None:
                        tau = answer.tau[0]
                        self.commands += 1
                        # Round trip state sent -> its command received (the IPC hand-over);
                        # not the first state if it waited for a controller to attach.
                        if n > 0 or self.retransmits == 0:
                            self.s2a.record(now_ns() - sent)
                            self.s2c.record(now_ns() - sent)
                        break
                    self.reject(why, answer)
                if self.stop():
                    return
                if waited_ns >= peer_timeout_s * 1e9:
                    raise RuntimeError(
                        f"no controller answered state {n} within {peer_timeout_s:.1f} s "
                        "(is controller-node running with --lockstep on the same --instance?)"
                    )
                t0 = now_ns()
                self.io.wait_command(wait_ns)
                waited_ns += now_ns() - t0
                if waited_ns - last_resend >= 100_000_000:
                    last_resend = waited_ns
                    self.io.send(self.io.info_pub, self.io.info_ev, self.info)
                    self.io.send(self.io.state_pub, self.io.state_ev, state)
                    self.retransmits += 1
            if n % TIMING_EVERY == 0 or n == ticks:
                self.publish_timing(n)
            if n == ticks:
                break
            assert tau is not None
            applied, saturated = self.link.step(tau, self.c.period_s, self.c.substeps)
            self.saturated_steps += saturated
        log(f"lockstep round trip (state sent -> command received): {self.s2a.line()}")

    # -- real time ---------------------------------------------------------------------------

    def advance(self, from_ns: int, to_ns: int, tau: float, max_step_ns: int) -> tuple[float, bool]:
        """Integrate from wall time from_ns to to_ns under tau, RK4 steps no longer than max_step."""
        if to_ns <= from_ns:
            return self.link.saturate(tau)
        n = -(-(to_ns - from_ns) // max(max_step_ns, 1))
        return self.link.step(tau, (to_ns - from_ns) * 1e-9, n)

    def run_realtime(self, end_s: Optional[float]) -> None:
        """At each deadline t_k integrate from t_(k-1) to t_k, applying each command from the
        instant it was sent (its stamp), and publish the state of t_k stamped t_k."""
        period_ns = self.c.period_ns
        max_step = period_ns // max(self.c.substeps, 1)
        tau = 0.0
        applied = 0.0
        last_cmd_ns: Optional[int] = None
        timed_out = True  # brakes on until the first command
        ending = False  # the last command was flagged FINAL
        seq = reports = 0
        last_report = now_ns()
        end_ns = None if end_s is None else int(end_s * 1e9)
        self.io.send(self.io.info_pub, self.io.info_ev, self.info)
        log("brakes on: holding q0 until the first command arrives")
        start = now_ns()
        next_deadline = start + period_ns
        sim_ns = next_deadline
        while not self.stop():
            # The schedule (transport::clock::Schedule): a wake-up more than a period late skips
            # the deadlines in between and counts them as missed.
            now = now_ns()
            if now > next_deadline + period_ns:
                skipped = (now - next_deadline) // period_ns
                self.missed += skipped
                next_deadline += skipped * period_ns
            deadline = next_deadline
            next_deadline += period_ns
            sleep_until(deadline, self.stop)
            wake = now_ns()
            self.lateness.record(wake - deadline)
            if self.stop() or (end_ns is not None and wake - start >= end_ns):
                break
            target = deadline
            if target - sim_ns > 1_000_000_000:
                log(f"lost {(target - sim_ns) / 1e9:.3f} s (machine stall): not integrating the gap")
                sim_ns = target - period_ns
            saturated = False
            for c in self.io.commands():
                why = self.check(c)
                if why is not None:
                    self.reject(why, c)
                    continue
                at = min(max(c.stamp_ns, sim_ns), target)
                if last_cmd_ns is not None:
                    before = self.watchdog_torque(tau) if timed_out else tau
                    applied, s = self.advance(sim_ns, at, before, max_step)
                    saturated = saturated or s
                sim_ns = at
                tau = c.tau[0]
                last_cmd_ns = wake
                ending = c.flags & w.command_flags.FINAL != 0
                self.commands += 1
                self.s2c.record(c.stamp_ns - c.state_stamp_ns)
                self.s2a.record(wake - c.state_stamp_ns)
            stale = last_cmd_ns is None or wake - last_cmd_ns > self.timeout_ns
            if stale != timed_out:
                if last_cmd_ns is not None and stale and ending:
                    # The end the controller announced: brakes on, as before its first command.
                    log(f"controller ended its run: brakes on (monotonic_ns={wake})")
                    last_cmd_ns, ending = None, False
                    self.link.qd = 0.0
                elif last_cmd_ns is not None and stale:
                    log(
                        f"watchdog engaged at monotonic_ns={wake}: no command for "
                        f"{self.timeout_ns / 1e6:.1f} ms, applying {self.c.watchdog}"
                    )
                    self.watchdog_engaged += 1
                elif not stale:
                    log(f"commands flowing at monotonic_ns={wake}: applying the commanded torque")
                timed_out = stale
            if last_cmd_ns is None:
                sim_ns = target  # brakes: the arm holds q0
            else:
                cmd = self.watchdog_torque(tau) if stale else tau
                applied, s = self.advance(sim_ns, target, cmd, max_step)
                saturated = saturated or s
                self.timeout_periods += stale
                sim_ns = target
            self.saturated_steps += saturated
            flags = 0
            if timed_out:
                flags |= w.state_flags.COMMAND_TIMEOUT
            if saturated:
                flags |= w.state_flags.TORQUE_SATURATED
            self.publish_state(seq, sim_ns, flags, applied)
            self.compute.record(now_ns() - wake)
            seq += 1
            if seq % TIMING_EVERY == 0 or sim_ns - last_report >= w.ANNOUNCE_MAX_INTERVAL_NS:
                reports += 1
                last_report = sim_ns
                self.publish_timing(reports)
        log(f"sensor-to-actuation (state stamp -> command picked up): {self.s2a.line()}")
        log(f"sensor-to-command (state stamp -> command stamp): {self.s2c.line()}")
        log(f"wake-up lateness: {self.lateness.line()}; {self.missed} periods missed")
        log(f"tick compute (wake-up -> state published): {self.compute.line()}")

    def summary(self) -> str:
        return (
            f"done: {self.states} states published, {self.commands} commands ({self.rejected} rejected), "
            f"{self.saturated_steps} saturated steps, {self.timeout_periods} periods without a fresh command, "
            f"watchdog engaged {self.watchdog_engaged} times, {self.retransmits} retransmits, "
            f"{self.missed} periods missed"
        )


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", required=True, type=Path, help="scenario file (TOML), the controller's")
    ap.add_argument("--instance", default="default", help="services live under armctl/<instance>/")
    ap.add_argument("--lockstep", action="store_true", help="wait for the answer to each state (deterministic)")
    ap.add_argument("--duration", type=float, help="run length, s (lockstep: simulated; real time: wall)")
    ap.add_argument("--peer-timeout", type=float, default=30.0, help="lockstep: give up after this long unanswered, s")
    ap.add_argument("--fifo-priority", type=int, help="real time: SCHED_FIFO with this priority (needs privileges)")
    ap.add_argument("--json-summary", type=Path, help="write the final counters and latencies (ns) to this file")
    a = ap.parse_args(argv)
    try:
        w.validate_instance(a.instance)
        cfg = load_config(a.config)
    except (ValueError, OSError, tomllib.TOMLDecodeError) as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    if a.duration is not None and not (math.isfinite(a.duration) and a.duration > 0):
        print(f"{PROG}: --duration must be > 0", file=sys.stderr)
        return 2

    stopping = False

    def on_signal(signum: int, _frame: Any) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    if not a.lockstep and not set_timer_slack_ns(1):
        log("could not set the timer slack to 1 ns; wake-ups may be up to 50 us late")
    if a.fifo_priority is not None and not a.lockstep:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(a.fifo_priority))
            log(f"SCHED_FIFO priority {a.fifo_priority}")
        except OSError as e:
            log(f"SCHED_FIFO {a.fifo_priority} refused ({e}); running with normal scheduling")

    if iox2_version() != IOX2_VERSION:
        print(
            f"{PROG}: iceoryx2 {iox2_version()} is installed; every process must use exactly {IOX2_VERSION} "
            "(pip install -r bridges/python/requirements.txt)",
            file=sys.stderr,
        )
        return 2
    try:
        io = Io(a.instance)
    except Exception as e:  # a port or the node could not be made: say which, exit cleanly
        print(f"{PROG}: {e}", file=sys.stderr)
        return 1
    code = 0
    plant = Plant(cfg, io, a.lockstep, lambda: stopping)
    try:
        mode = "lockstep" if a.lockstep else "realtime"
        log(
            f"plant up on instance {a.instance} ({mode}): {MODEL}, {cfg.rate_hz} Hz, {cfg.substeps} RK4 substeps, "
            f"theta = (I {cfg.inertia}, F {cfg.friction}, mgd {cfg.mgd}), iceoryx2 {iox2_version()}"
        )
        # No cyclic-GC pauses inside the loop: its objects are freed by reference counting.
        gc.collect()
        gc.disable()
        if a.lockstep:
            duration = a.duration if a.duration is not None else cfg.duration_s
            plant.run_lockstep(round(duration * cfg.rate_hz), a.peer_timeout)
        else:
            plant.run_realtime(a.duration)
        log(plant.summary())
    except Exception as e:
        log(f"error: {e}")
        code = 1
    finally:
        gc.enable()
        io.close()
    if a.json_summary is not None:
        import json

        def h(x: Histogram) -> dict[str, int]:
            p50, p90, p99 = x.percentiles((0.5, 0.9, 0.99))
            return {"count": x.count, "p50_ns": p50, "p90_ns": p90, "p99_ns": p99, "max_ns": x.max}

        a.json_summary.write_text(
            json.dumps(
                {
                    "mode": "lockstep" if a.lockstep else "realtime",
                    "states": plant.states,
                    "commands": plant.commands,
                    "rejected_commands": plant.rejected,
                    "timeout_periods": plant.timeout_periods,
                    "watchdog_engaged": plant.watchdog_engaged,
                    "retransmits": plant.retransmits,
                    "missed_periods": plant.missed,
                    "sensor_to_actuation": h(plant.s2a),
                    "sensor_to_command": h(plant.s2c),
                    "lateness": h(plant.lateness),
                    "compute": h(plant.compute),
                },
                indent=2,
            )
        )
    return code


if __name__ == "__main__":
    sys.exit(main())
