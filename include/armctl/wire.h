/*
 * armctl wire contract for C11 and C++17: the fixed-layout messages exchanged over iceoryx2 0.10
 * zero-copy publish/subscribe by the controller, the plant (simulator or hardware bridge) and the
 * monitor. The Rust definition in crates/msgs/src/lib.rs is authoritative; tests/wire_c_header.rs
 * compiles this header and compares every size, alignment, offset, field type and constant with
 * the Rust compiler's layout (msgs::layout::all()). Behaviour and rates: docs/WIRE.md.
 *
 * Naming: each Rust type `X` is `armctl_X` here (`typedef struct armctl_X {...} armctl_X;`), with
 * the Rust field names unchanged; constants are `ARMCTL_` macros so they work in array bounds and
 * preprocessor conditions in both languages.
 *
 * Conventions (see docs/WIRE.md): joint vectors hold ARMCTL_MAX_DOF entries, only the first `dof`
 * are meaningful and the rest must be zero; units rad, rad/s, N m, joint order of the arm model;
 * `stamp_ns` is CLOCK_MONOTONIC ns in real time, simulated ns since the start in lockstep; `seq`
 * starts at 0 and grows by 1 per message of a publisher (a reader may see gaps); a plant restart
 * is a JointState seq of 0 after a higher one, with a stamp not older than the last; any other
 * seq that does not increase is rejected. All integers are native-endian (the peers share one
 * machine's memory). docs/WIRE.md is the one description of timing, cadence and checks; the
 * comments here only summarise it.
 */
#ifndef ARMCTL_WIRE_H
#define ARMCTL_WIRE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
#define ARMCTL_STATIC_ASSERT(cond, msg) static_assert(cond, msg)
#define ARMCTL_ALIGNOF(t) alignof(t)
extern "C" {
#else
#define ARMCTL_STATIC_ASSERT(cond, msg) _Static_assert(cond, msg)
#define ARMCTL_ALIGNOF(t) _Alignof(t)
#endif

/* Version of the contract; a peer announcing another one is refused (PlantInfo handshake). */
#define ARMCTL_WIRE_VERSION 3u
/* Largest number of joints any message carries. */
#define ARMCTL_MAX_DOF 7
/* Largest number of parameter estimates ControllerStatus carries: 10 inertial parameters per body
 * plus viscous and Coulomb friction per joint, (10 + 2) x ARMCTL_MAX_DOF = 84. */
#define ARMCTL_MAX_PARAMS ((10 + 2) * ARMCTL_MAX_DOF)
/* Bytes of PlantInfo.model (NUL-padded ASCII; at most 31 characters are sent). */
#define ARMCTL_MODEL_NAME_LEN 32
/* PlantInfo (then PlantTiming) after every this many states, at start, with every lockstep
 * retransmit, and never more than ARMCTL_ANNOUNCE_MAX_INTERVAL_NS apart. */
#define ARMCTL_ANNOUNCE_EVERY_STATES 20
#define ARMCTL_ANNOUNCE_MAX_INTERVAL_NS 500000000
/* Real time: a JointState stamped more than this ahead of the receiver's CLOCK_MONOTONIC is
 * rejected, ns. */
#define ARMCTL_MAX_STAMP_AHEAD_NS 1000000
/* The controller's default tick phase after each state's stamp (timer clock), ns: a real-time
 * plant's state must be visible well within it, or the controller's tick is stale. */
#define ARMCTL_DEFAULT_PHASE_AFTER_STATE_NS 250000

/* Service names: ARMCTL_SERVICE_PREFIX "<instance>/" <service>, e.g. "armctl/lab1/joint_state". */
#define ARMCTL_SERVICE_PREFIX "armctl/"
#define ARMCTL_SERVICE_JOINT_STATE "joint_state"             /* plant -> controller: JointState */
#define ARMCTL_SERVICE_TORQUE_COMMAND "torque_command"       /* controller -> plant: TorqueCommand */
#define ARMCTL_SERVICE_CONTROLLER_STATUS "controller_status" /* controller -> monitors */
#define ARMCTL_SERVICE_LOOP_TIMING "loop_timing"             /* controller -> monitors */
#define ARMCTL_SERVICE_PLANT_INFO "plant_info"               /* plant -> controller: handshake */
#define ARMCTL_SERVICE_PLANT_TIMING "plant_timing"           /* plant -> controller, monitors */
#define ARMCTL_SERVICE_EVENTS "events"                       /* controller -> monitors: ControllerEvent */
#define ARMCTL_SERVICE_CONTROL "control" /* request-response: ControlRequest -> ControlResponse */
/* Appended to a pub/sub service name: its iceoryx2 event service (wake-ups after a publish). */
#define ARMCTL_EVENT_SUFFIX "/event"
/* Instance names: 1..64 of [A-Za-z0-9._-], not starting with '.'. */
#define ARMCTL_MAX_INSTANCE_LEN 64

/* iceoryx2 type names: a C/C++ publisher or subscriber must announce exactly these (with the size
 * and alignment asserted below), or iceoryx2 refuses to connect it to the Rust peers. */
#define ARMCTL_JOINT_STATE_TYPE_NAME "armctl::JointState"
#define ARMCTL_TORQUE_COMMAND_TYPE_NAME "armctl::TorqueCommand"
#define ARMCTL_PLANT_INFO_TYPE_NAME "armctl::PlantInfo"
#define ARMCTL_LATENCY_SUMMARY_TYPE_NAME "armctl::LatencySummary"
#define ARMCTL_PLANT_TIMING_TYPE_NAME "armctl::PlantTiming"
#define ARMCTL_CONTROLLER_STATUS_TYPE_NAME "armctl::ControllerStatus"
#define ARMCTL_LOOP_TIMING_TYPE_NAME "armctl::LoopTiming"
#define ARMCTL_CONTROLLER_EVENT_TYPE_NAME "armctl::ControllerEvent"
#define ARMCTL_CONTROL_REQUEST_TYPE_NAME "armctl::ControlRequest"
#define ARMCTL_CONTROL_RESPONSE_TYPE_NAME "armctl::ControlResponse"

/* The control service (docs/WIRE.md, "Control service"): ControlRequest.command and .origin. */
#define ARMCTL_CONTROL_COMMAND_STOP 1u   /* enter the safe state (reason 7, operator stop) */
#define ARMCTL_CONTROL_COMMAND_RESUME 2u /* lift an operator stop (local origin only) */
#define ARMCTL_CONTROL_COMMAND_QUERY 3u  /* change nothing; answer with the state */
#define ARMCTL_CONTROL_ORIGIN_LOCAL 1u   /* a process on this host */
#define ARMCTL_CONTROL_ORIGIN_REMOTE 2u  /* forwarded by a gateway */
/* Length of ControlRequest.reason; ControlResponse.message is twice as long (UTF-8, NUL-padded). */
#define ARMCTL_CONTROL_TEXT_LEN 64

/* JointState.flags bits (unlisted bits are reserved and sent as zero). */
#define ARMCTL_STATE_HAS_MEASURED_TORQUE (1u << 0) /* tau_measured holds a measurement, else 0 */
#define ARMCTL_STATE_COMMAND_TIMEOUT (1u << 1)     /* no fresh command: watchdog (or brakes) act */
#define ARMCTL_STATE_TORQUE_SATURATED (1u << 2)    /* applied torque clipped at the plant limits */
#define ARMCTL_STATE_LOCKSTEP (1u << 3)            /* the plant waits for the answer to this state */
#define ARMCTL_STATE_END_OF_RUN (1u << 4)          /* last state of a finite run */

/* TorqueCommand.flags bits, set by the controller; a plant applies a command whatever they are. */
#define ARMCTL_COMMAND_SAFE (1u << 0)  /* the controller's safe action (it is in its safe state) */
#define ARMCTL_COMMAND_FINAL (1u << 1) /* the controller ends its run: the watchdog timeout after
                                          it is the expected end (brakes on, logged at INFO) */

/* ControllerStatus.flags bits (unlisted bits are reserved and sent as zero). */
#define ARMCTL_STATUS_STALE_STATE (1u << 0)    /* no fresh state this tick; previous one used */
#define ARMCTL_STATUS_LOCKSTEP (1u << 1)       /* the controller runs in lockstep */
#define ARMCTL_STATUS_FINISHED (1u << 2)       /* the run is over: last status */
#define ARMCTL_STATUS_SAFE_STATE (1u << 3)     /* safe state, reason in safe_reason */
#define ARMCTL_STATUS_TORQUE_CLIPPED (1u << 4) /* last command clipped by the output limits */

/* ControllerEvent.kind values (docs/WIRE.md, "Event kinds", gives code, value, threshold). */
#define ARMCTL_EVENT_KIND_SAFE 1u            /* entered the safe state; code = safe reason */
#define ARMCTL_EVENT_KIND_RESUMED 2u         /* left the safe state */
#define ARMCTL_EVENT_KIND_REJECTED 3u        /* a state rejected; state_seq, code = rejection kind */
#define ARMCTL_EVENT_KIND_PLANT_RESTARTED 4u /* the plant's seq began again; state_seq = new seq */
#define ARMCTL_EVENT_KIND_PLANT_CHANGED 5u   /* the announcement differs from the accepted one */
#define ARMCTL_EVENT_KIND_PLANT_INVALID 6u   /* an invalid announcement; code = defect */
#define ARMCTL_EVENT_KIND_PLANT_RESTORED 7u  /* the accepted announcement again */
#define ARMCTL_EVENT_KIND_LAW_FAULT 8u       /* the law's fault: value crossed threshold */

/* Measured joint state; published by the plant on "joint_state". 192 bytes. */
typedef struct armctl_JointState {
    uint64_t seq;                          /* 0, 1, 2, ...; a lockstep retransmit repeats it */
    uint64_t stamp_ns;                     /* when q, qd were sampled, ns (clock: see above) */
    uint32_t dof;                          /* number of valid joints, <= ARMCTL_MAX_DOF */
    uint32_t flags;                        /* ARMCTL_STATE_* bits */
    double q[ARMCTL_MAX_DOF];              /* joint positions, rad */
    double qd[ARMCTL_MAX_DOF];             /* joint velocities, rad/s */
    double tau_measured[ARMCTL_MAX_DOF];   /* measured (simulator: applied) torques, N m */
} armctl_JointState;

/* Joint torque command answering one JointState; published by the controller on
 * "torque_command". 96 bytes. */
typedef struct armctl_TorqueCommand {
    uint64_t seq;            /* 0, 1, 2, ... per command sent */
    uint64_t stamp_ns;       /* when computed, ns (lockstep: the answered state's stamp) */
    uint64_t state_seq;      /* seq of the JointState answered */
    uint64_t state_stamp_ns; /* stamp_ns of that state, echoed (latency measurement, age check) */
    uint32_t dof;            /* must equal the plant's dof */
    uint32_t flags;          /* ARMCTL_COMMAND_* bits */
    double tau[ARMCTL_MAX_DOF]; /* joint torques, N m; entries >= dof must be 0 */
} armctl_TorqueCommand;

/* What the plant is (the handshake) and its limits; published by the plant on "plant_info" at
 * start-up, after every ARMCTL_ANNOUNCE_EVERY_STATES states, at least every
 * ARMCTL_ANNOUNCE_MAX_INTERVAL_NS and with every lockstep retransmit. Limits: +inf (-inf for
 * q_min) = none; entries past dof are 0. 288 bytes. */
typedef struct armctl_PlantInfo {
    uint32_t wire_version;                /* ARMCTL_WIRE_VERSION */
    uint32_t dof;                         /* joints of the arm */
    double rate_hz;                       /* JointState publishing rate, Hz */
    uint8_t model[ARMCTL_MODEL_NAME_LEN]; /* arm model id, NUL-padded ASCII, e.g. "lewis" */
    uint64_t command_timeout_ns;          /* command watchdog timeout, ns */
    uint32_t lockstep;                    /* 1 in lockstep, 0 in real time */
    uint32_t _reserved;                   /* 0 */
    double tau_max[ARMCTL_MAX_DOF];       /* |tau_i| the plant applies at most (saturates), N m */
    double qd_max[ARMCTL_MAX_DOF];        /* |qd_i| limit, rad/s */
    double q_min[ARMCTL_MAX_DOF];         /* lower position limit, rad */
    double q_max[ARMCTL_MAX_DOF];         /* upper position limit, rad */
} armctl_PlantInfo;

/* Distribution of one quantity since the start of the run, ns. 64 bytes. */
typedef struct armctl_LatencySummary {
    uint64_t count;     /* samples recorded */
    uint64_t p50_ns;    /* median, ns */
    uint64_t p90_ns;    /* 90th percentile, ns */
    uint64_t p99_ns;    /* 99th percentile, ns */
    uint64_t p999_ns;   /* 99.9th percentile, ns */
    uint64_t p9999_ns;  /* 99.99th percentile, ns */
    uint64_t max_ns;    /* maximum, ns */
    double mean_ns;     /* mean, ns */
} armctl_LatencySummary;

/* The plant's view of the loop; published by the plant on "plant_timing" right after each
 * PlantInfo of the cadence: after every ARMCTL_ANNOUNCE_EVERY_STATES states and at least every
 * ARMCTL_ANNOUNCE_MAX_INTERVAL_NS (also while it publishes no state). 240 bytes. */
typedef struct armctl_PlantTiming {
    uint64_t seq;                              /* report counter (see docs/WIRE.md) */
    uint64_t stamp_ns;                         /* when sent, CLOCK_MONOTONIC ns (both modes) */
    uint64_t states;                           /* JointStates published so far */
    uint64_t commands;                         /* commands applied so far */
    uint64_t rejected_commands;                /* commands rejected so far */
    uint64_t timeout_periods;                  /* periods integrated under the watchdog */
    armctl_LatencySummary sensor_to_command;   /* state stamp -> command stamp */
    armctl_LatencySummary sensor_to_actuation; /* state stamp -> command picked up by the plant */
    armctl_LatencySummary lateness;            /* the plant's wake-up lateness */
} armctl_PlantTiming;

/* Controller state at the status rate; published by the controller on "controller_status".
 * 888 bytes. */
typedef struct armctl_ControllerStatus {
    uint64_t seq;                     /* 0, 1, 2, ... per status */
    uint64_t stamp_ns;                /* when sent, ns (lockstep: the last state's stamp) */
    double t;                         /* trajectory time, s */
    uint32_t law_id;                  /* control law id (arm_core::law::LawId) */
    uint32_t dof;                     /* joints */
    uint32_t n_estimates;             /* valid entries of theta_hat */
    uint32_t flags;                   /* ARMCTL_STATUS_* bits */
    uint32_t safe_reason;             /* 0 = not safe, else arm_core::safety::SafeReason */
    uint32_t _reserved;               /* 0 */
    double theta_hat[ARMCTL_MAX_PARAMS]; /* parameter estimates, model's parameter order */
    double q_err[ARMCTL_MAX_DOF];     /* tracking error q - q_d, rad */
    double s[ARMCTL_MAX_DOF];         /* composite error qd_err + Lambda q_err, rad/s */
    double tau[ARMCTL_MAX_DOF];       /* last commanded torque, N m */
} armctl_ControllerStatus;

/* The controller's loop timing since the start; published on "loop_timing" with each status.
 * 312 bytes. */
typedef struct armctl_LoopTiming {
    uint64_t seq;                    /* same as the ControllerStatus sent with it */
    uint64_t stamp_ns;               /* same as the ControllerStatus sent with it */
    uint64_t period_ns;              /* nominal period, ns */
    uint64_t ticks;                  /* ticks executed */
    uint64_t missed_ticks;           /* periods skipped after waking more than a period late */
    uint64_t stale_ticks;            /* ticks that found no new state */
    armctl_LatencySummary lateness;  /* wake-up minus deadline */
    armctl_LatencySummary compute;   /* wake-up to torque published */
    armctl_LatencySummary state_age; /* wake-up minus the stamp of the state used */
    armctl_LatencySummary period;    /* time between consecutive ticks */
    uint32_t lockstep;               /* 1 in lockstep (lateness, state_age then empty) */
    uint32_t _reserved;              /* 0 */
} armctl_LoopTiming;

/* One event of the controller's guard; published on "events", queued by the loop and sent with
 * each status (repeats of a waiting event and overflow counted in dropped). 64 bytes. */
typedef struct armctl_ControllerEvent {
    uint64_t seq;       /* 0, 1, 2, ... per event published (a gap: one lost on the way) */
    uint64_t stamp_ns;  /* when it happened (lockstep: the stamp of the last tick's state) */
    double t;           /* trajectory time of the last tick, s */
    uint32_t kind;      /* ARMCTL_EVENT_KIND_* */
    uint32_t code;      /* safe reason, rejection kind or announcement defect, else 0 */
    uint64_t state_seq; /* the state concerned (rejected, restart), else 0 */
    double value;       /* kind-specific measure (law fault, rejected value), else 0 */
    double threshold;   /* the limit value crossed, else 0 */
    uint64_t dropped;   /* events not queued before this one, total so far */
} armctl_ControllerEvent;

/* A supervisor's request on "control" (request-response), answered by one ControlResponse.
 * 80 bytes. */
typedef struct armctl_ControlRequest {
    uint64_t stamp_ns;                       /* the client's CLOCK_MONOTONIC when sent */
    uint32_t command;                        /* ARMCTL_CONTROL_COMMAND_* */
    uint32_t origin;                         /* ARMCTL_CONTROL_ORIGIN_* */
    uint8_t reason[ARMCTL_CONTROL_TEXT_LEN]; /* why, UTF-8, NUL-padded */
} armctl_ControlRequest;

/* The controller's answer: what it did and its state after the request. 160 bytes. */
typedef struct armctl_ControlResponse {
    uint64_t stamp_ns;                            /* when it answered, CLOCK_MONOTONIC */
    double t;                                     /* trajectory time of the last tick, s */
    uint32_t command;                             /* the request's command */
    uint32_t accepted;                            /* 1 carried out, 0 refused (see message) */
    uint32_t safe;                                /* 1 in the safe state after the request */
    uint32_t safe_reason;                         /* as ControllerStatus.safe_reason, else 0 */
    uint8_t message[2 * ARMCTL_CONTROL_TEXT_LEN]; /* what happened or why not, UTF-8 */
} armctl_ControlResponse;

/* The layout as the Rust compiler lays it out: a drifted copy of this header fails to compile. */
#define ARMCTL_ASSERT_LAYOUT(t, size) \
    ARMCTL_STATIC_ASSERT(sizeof(t) == (size), #t " size"); \
    ARMCTL_STATIC_ASSERT(ARMCTL_ALIGNOF(t) == 8, #t " alignment")
#define ARMCTL_ASSERT_OFFSET(t, f, off) ARMCTL_STATIC_ASSERT(offsetof(t, f) == (off), #t "." #f " offset")

ARMCTL_ASSERT_LAYOUT(armctl_JointState, 192);
ARMCTL_ASSERT_OFFSET(armctl_JointState, seq, 0);
ARMCTL_ASSERT_OFFSET(armctl_JointState, stamp_ns, 8);
ARMCTL_ASSERT_OFFSET(armctl_JointState, dof, 16);
ARMCTL_ASSERT_OFFSET(armctl_JointState, flags, 20);
ARMCTL_ASSERT_OFFSET(armctl_JointState, q, 24);
ARMCTL_ASSERT_OFFSET(armctl_JointState, qd, 80);
ARMCTL_ASSERT_OFFSET(armctl_JointState, tau_measured, 136);

ARMCTL_ASSERT_LAYOUT(armctl_TorqueCommand, 96);
ARMCTL_ASSERT_OFFSET(armctl_TorqueCommand, seq, 0);
ARMCTL_ASSERT_OFFSET(armctl_TorqueCommand, stamp_ns, 8);
ARMCTL_ASSERT_OFFSET(armctl_TorqueCommand, state_seq, 16);
ARMCTL_ASSERT_OFFSET(armctl_TorqueCommand, state_stamp_ns, 24);
ARMCTL_ASSERT_OFFSET(armctl_TorqueCommand, dof, 32);
ARMCTL_ASSERT_OFFSET(armctl_TorqueCommand, flags, 36);
ARMCTL_ASSERT_OFFSET(armctl_TorqueCommand, tau, 40);

ARMCTL_ASSERT_LAYOUT(armctl_PlantInfo, 288);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, wire_version, 0);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, dof, 4);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, rate_hz, 8);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, model, 16);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, command_timeout_ns, 48);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, lockstep, 56);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, _reserved, 60);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, tau_max, 64);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, qd_max, 120);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, q_min, 176);
ARMCTL_ASSERT_OFFSET(armctl_PlantInfo, q_max, 232);

ARMCTL_ASSERT_LAYOUT(armctl_LatencySummary, 64);
ARMCTL_ASSERT_OFFSET(armctl_LatencySummary, count, 0);
ARMCTL_ASSERT_OFFSET(armctl_LatencySummary, p50_ns, 8);
ARMCTL_ASSERT_OFFSET(armctl_LatencySummary, p90_ns, 16);
ARMCTL_ASSERT_OFFSET(armctl_LatencySummary, p99_ns, 24);
ARMCTL_ASSERT_OFFSET(armctl_LatencySummary, p999_ns, 32);
ARMCTL_ASSERT_OFFSET(armctl_LatencySummary, p9999_ns, 40);
ARMCTL_ASSERT_OFFSET(armctl_LatencySummary, max_ns, 48);
ARMCTL_ASSERT_OFFSET(armctl_LatencySummary, mean_ns, 56);

ARMCTL_ASSERT_LAYOUT(armctl_PlantTiming, 240);
ARMCTL_ASSERT_OFFSET(armctl_PlantTiming, seq, 0);
ARMCTL_ASSERT_OFFSET(armctl_PlantTiming, stamp_ns, 8);
ARMCTL_ASSERT_OFFSET(armctl_PlantTiming, states, 16);
ARMCTL_ASSERT_OFFSET(armctl_PlantTiming, commands, 24);
ARMCTL_ASSERT_OFFSET(armctl_PlantTiming, rejected_commands, 32);
ARMCTL_ASSERT_OFFSET(armctl_PlantTiming, timeout_periods, 40);
ARMCTL_ASSERT_OFFSET(armctl_PlantTiming, sensor_to_command, 48);
ARMCTL_ASSERT_OFFSET(armctl_PlantTiming, sensor_to_actuation, 112);
ARMCTL_ASSERT_OFFSET(armctl_PlantTiming, lateness, 176);

ARMCTL_ASSERT_LAYOUT(armctl_ControllerStatus, 888);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, seq, 0);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, stamp_ns, 8);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, t, 16);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, law_id, 24);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, dof, 28);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, n_estimates, 32);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, flags, 36);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, safe_reason, 40);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, _reserved, 44);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, theta_hat, 48);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, q_err, 720);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, s, 776);
ARMCTL_ASSERT_OFFSET(armctl_ControllerStatus, tau, 832);

ARMCTL_ASSERT_LAYOUT(armctl_LoopTiming, 312);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, seq, 0);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, stamp_ns, 8);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, period_ns, 16);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, ticks, 24);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, missed_ticks, 32);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, stale_ticks, 40);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, lateness, 48);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, compute, 112);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, state_age, 176);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, period, 240);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, lockstep, 304);
ARMCTL_ASSERT_OFFSET(armctl_LoopTiming, _reserved, 308);

ARMCTL_ASSERT_LAYOUT(armctl_ControllerEvent, 64);
ARMCTL_ASSERT_OFFSET(armctl_ControllerEvent, seq, 0);
ARMCTL_ASSERT_OFFSET(armctl_ControllerEvent, stamp_ns, 8);
ARMCTL_ASSERT_OFFSET(armctl_ControllerEvent, t, 16);
ARMCTL_ASSERT_OFFSET(armctl_ControllerEvent, kind, 24);
ARMCTL_ASSERT_OFFSET(armctl_ControllerEvent, code, 28);
ARMCTL_ASSERT_OFFSET(armctl_ControllerEvent, state_seq, 32);
ARMCTL_ASSERT_OFFSET(armctl_ControllerEvent, value, 40);
ARMCTL_ASSERT_OFFSET(armctl_ControllerEvent, threshold, 48);
ARMCTL_ASSERT_OFFSET(armctl_ControllerEvent, dropped, 56);

ARMCTL_ASSERT_LAYOUT(armctl_ControlRequest, 80);
ARMCTL_ASSERT_OFFSET(armctl_ControlRequest, stamp_ns, 0);
ARMCTL_ASSERT_OFFSET(armctl_ControlRequest, command, 8);
ARMCTL_ASSERT_OFFSET(armctl_ControlRequest, origin, 12);
ARMCTL_ASSERT_OFFSET(armctl_ControlRequest, reason, 16);

ARMCTL_ASSERT_LAYOUT(armctl_ControlResponse, 160);
ARMCTL_ASSERT_OFFSET(armctl_ControlResponse, stamp_ns, 0);
ARMCTL_ASSERT_OFFSET(armctl_ControlResponse, t, 8);
ARMCTL_ASSERT_OFFSET(armctl_ControlResponse, command, 16);
ARMCTL_ASSERT_OFFSET(armctl_ControlResponse, accepted, 20);
ARMCTL_ASSERT_OFFSET(armctl_ControlResponse, safe, 24);
ARMCTL_ASSERT_OFFSET(armctl_ControlResponse, safe_reason, 28);
ARMCTL_ASSERT_OFFSET(armctl_ControlResponse, message, 32);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* ARMCTL_WIRE_H */
