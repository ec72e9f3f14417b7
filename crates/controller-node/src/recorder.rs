//! Per-tick recording off the real-time thread. The loop pushes a fixed-size record into a
//! wait-free SPSC ring (rtrb); a writer thread formats `trace.csv` (control signals: in lockstep
//! identical bit for bit between runs) and `timing.csv` (per-tick wall-clock timing), and
//! accumulates the tracking statistics. Real-time mode never blocks on a full ring (the record is dropped and counted);
//! lockstep waits for space, so a lockstep trace is always complete.
//!
//! Crash safety: the writer formats whole rows into a buffer and hands the buffer to the kernel
//! with write(2) every [`HANDOFF_EVERY`] (or once [`HANDOFF_BYTES`] are pending), so every row
//! older than that is in the page cache, which a `kill -9` of this process does not lose. A
//! buffer always ends at a row boundary: the files never end in a partial row written by us.
//! (The one window left: the kernel may cut a write(2) at a page boundary when SIGKILL arrives
//! during the copy, a few microseconds every 20 ms; [`trim_partial_row`] repairs that, and
//! `armctl run` applies it to the files of a controller that died.)

use anyhow::{Context, Result};
use arm_core::task::MAX_TASK;
use msgs::{MAX_DOF, MAX_PARAMS};
use serde::Serialize;
use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::thread::JoinHandle;
use std::time::Duration;

const RING_CAPACITY: usize = 1 << 14;
/// Pending rows go to the OS at least this often (the bound on rows lost to a `kill -9`, plus
/// what is still in the ring: the writer drains it every [`POLL`]).
pub const HANDOFF_EVERY: Duration = Duration::from_millis(20);
/// ... or as soon as this many bytes are pending (lockstep runs tens of times faster than real
/// time).
pub const HANDOFF_BYTES: usize = 64 << 10;
/// The writer's sleep when the ring is empty.
const POLL: Duration = Duration::from_millis(2);

/// Bits of the `flags` column of trace.csv: what the controller knew about this tick.
pub mod trace_flags {
    /// The controller was in its safe state: the command is the safe action.
    pub const SAFE: u32 = 1 << 0;
    /// No fresh valid state this tick: the previous one was reused.
    pub const STALE: u32 = 1 << 1;
    /// The command was clipped by the effective torque or rate limit.
    pub const CLIPPED: u32 = 1 << 2;
    /// The plant reported its previous step saturated (`state_flags::TORQUE_SATURATED`).
    pub const SATURATED: u32 = 1 << 3;
    /// The newest state was rejected by validation this tick.
    pub const REJECTED: u32 = 1 << 4;
}

/// One controller tick, as recorded.
#[derive(Debug, Clone, Copy)]
pub struct TraceRecord {
    pub t: f64,
    /// Tick number (= the seq of the command sent): consecutive, so a lost record shows.
    pub seq: u64,
    pub state_seq: u64,
    pub q: [f64; MAX_DOF],
    pub qd: [f64; MAX_DOF],
    /// The law's reference: q_d (joint-space law) or x_d (task-space law, first m entries).
    pub q_des: [f64; MAX_DOF],
    pub qd_des: [f64; MAX_DOF],
    /// Task-space laws: x and x' of the state used (zero for joint-space laws).
    pub x: [f64; MAX_TASK],
    pub xd: [f64; MAX_TASK],
    pub tau: [f64; MAX_DOF],
    pub theta: [f64; MAX_PARAMS],
    pub lateness_ns: u64,
    pub compute_ns: u64,
    pub state_age_ns: u64,
    /// [`trace_flags`] bits.
    pub flags: u32,
}

impl TraceRecord {
    /// All zero: the starting point of a record.
    pub const BLANK: Self = Self {
        t: 0.0,
        seq: 0,
        state_seq: 0,
        q: [0.0; MAX_DOF],
        qd: [0.0; MAX_DOF],
        q_des: [0.0; MAX_DOF],
        qd_des: [0.0; MAX_DOF],
        x: [0.0; MAX_TASK],
        xd: [0.0; MAX_TASK],
        tau: [0.0; MAX_DOF],
        theta: [0.0; MAX_PARAMS],
        lateness_ns: 0,
        compute_ns: 0,
        state_age_ns: 0,
        flags: 0,
    };
}

/// Tracking statistics over the whole run; the tail is the last 20 % of its duration.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Tracking {
    pub samples: u64,
    /// "joint": the errors below are q~ per joint (rad or m); "task": x~ per task coordinate
    /// of a task-space law (m, or rad for an angle).
    pub space: &'static str,
    pub rms_rad: Vec<f64>,
    pub tail_max_abs_rad: Vec<f64>,
    pub max_abs_rad: Vec<f64>,
    pub tail_start_s: f64,
    /// True when the run completed: the tail is exactly the last 20 % of the planned duration;
    /// false: the last 20 % of what ran, to 100 ms.
    pub tail_exact: bool,
    pub tau_peak_nm: Vec<f64>,
    pub tau_rms_nm: Vec<f64>,
}

pub struct Recorder {
    producer: rtrb::Producer<TraceRecord>,
    blocking: bool,
    pub dropped: u64,
    writer: JoinHandle<Result<Tracking>>,
}

impl Recorder {
    /// `out`: directory for trace.csv (none: statistics only). `theta_names` label the
    /// estimate columns.
    /// `planned_s`: the planned run length (the tail is its last 20 %).
    /// `task`: the task dimension m of a task-space law (0: a joint-space law): its rows record
    /// x, x' and the reference x_d, x'_d, and the tracking statistics are those of x~.
    pub fn start(
        out: Option<&Path>,
        dof: usize,
        task: usize,
        theta_names: &[String],
        blocking: bool,
        planned_s: f64,
    ) -> Result<Self> {
        let (mut producer, mut consumer) = rtrb::RingBuffer::new(RING_CAPACITY);
        // Touch every slot now: the loop then never page-faults on a fresh slot during the first
        // seconds of a run (the ring is ~16 MB), and the resident size is flat from the start.
        while producer.push(TraceRecord::BLANK).is_ok() {}
        while consumer.pop().is_ok() {}
        let file = match out {
            Some(dir) => {
                let mut sink = Sink::create(dir)?;
                write_header(&mut sink.trace.pending, dof, task, theta_names)?;
                writeln!(sink.timing.pending, "{TIMING_HEADER}")?;
                sink.hand_off()?;
                Some(sink)
            }
            None => None,
        };
        let n_theta = theta_names.len();
        let writer = std::thread::Builder::new()
            .name("trace-writer".into())
            .spawn(move || writer_loop(consumer, file, dof, task, n_theta, planned_s))
            .context("cannot start the trace writer thread")?;
        Ok(Self {
            producer,
            blocking,
            dropped: 0,
            writer,
        })
    }

    /// Hand a record to the writer: never allocates; blocks only in lockstep.
    #[inline]
    pub fn push(&mut self, rec: TraceRecord) {
        let mut rec = rec;
        loop {
            match self.producer.push(rec) {
                Ok(()) => return,
                Err(rtrb::PushError::Full(r)) if self.blocking => {
                    rec = r;
                    std::thread::sleep(Duration::from_micros(200));
                }
                Err(_) => {
                    self.dropped += 1;
                    return;
                }
            }
        }
    }

    /// Flush everything recorded and return the tracking statistics.
    pub fn finish(self) -> Result<(Tracking, u64)> {
        let dropped = self.dropped;
        drop(self.producer);
        let t = self
            .writer
            .join()
            .map_err(|_| anyhow::anyhow!("trace writer thread panicked"))??;
        Ok((t, dropped))
    }
}

const TIMING_HEADER: &str = "t,state_seq,lateness_us,compute_us,state_age_us";

/// One output file and its rows not yet handed to the OS.
struct Pending {
    file: File,
    pending: Vec<u8>,
    name: &'static str,
}

impl Pending {
    fn create(dir: &Path, name: &'static str) -> Result<Self> {
        let path = dir.join(name);
        let file = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        Ok(Self {
            file,
            pending: Vec::with_capacity(2 * HANDOFF_BYTES),
            name,
        })
    }
    /// One write(2) of whole rows (write_all retries a short write).
    fn hand_off(&mut self) -> Result<()> {
        if !self.pending.is_empty() {
            self.file
                .write_all(&self.pending)
                .with_context(|| format!("writing {}", self.name))?;
            self.pending.clear();
        }
        Ok(())
    }
}

/// trace.csv and timing.csv.
struct Sink {
    trace: Pending,
    timing: Pending,
    since: std::time::Instant,
}

impl Sink {
    fn create(dir: &Path) -> Result<Self> {
        Ok(Self {
            trace: Pending::create(dir, "trace.csv")?,
            timing: Pending::create(dir, "timing.csv")?,
            since: std::time::Instant::now(),
        })
    }
    fn hand_off(&mut self) -> Result<()> {
        self.trace.hand_off()?;
        self.timing.hand_off()?;
        self.since = std::time::Instant::now();
        Ok(())
    }
    fn due(&self) -> bool {
        self.trace.pending.len() >= HANDOFF_BYTES
            || (!self.trace.pending.is_empty() && self.since.elapsed() >= HANDOFF_EVERY)
    }
    fn close(mut self) -> Result<()> {
        self.hand_off()?;
        for p in [self.trace, self.timing] {
            p.file.sync_all().ok();
        }
        Ok(())
    }
}

fn write_header(w: &mut impl Write, dof: usize, task: usize, theta_names: &[String]) -> std::io::Result<()> {
    write!(w, "t,seq,state_seq")?;
    let columns: &[(&str, usize)] = if task == 0 {
        &[("q", dof), ("qd", dof), ("q_des", dof), ("qd_des", dof), ("tau", dof)]
    } else {
        &[
            ("q", dof),
            ("qd", dof),
            ("x", task),
            ("xd", task),
            ("x_des", task),
            ("xd_des", task),
            ("tau", dof),
        ]
    };
    for (prefix, n) in columns {
        for j in 1..=*n {
            write!(w, ",{prefix}{j}")?;
        }
    }
    for n in theta_names {
        write!(w, ",theta_{n}")?;
    }
    writeln!(w, ",flags")
}

fn write_row(
    w: &mut impl Write,
    timing: &mut impl Write,
    r: &TraceRecord,
    dof: usize,
    task: usize,
    n_theta: usize,
) -> std::io::Result<()> {
    write!(w, "{},{},{}", r.t, r.seq, r.state_seq)?;
    let columns: &[&[f64]] = if task == 0 {
        &[
            &r.q[..dof],
            &r.qd[..dof],
            &r.q_des[..dof],
            &r.qd_des[..dof],
            &r.tau[..dof],
        ]
    } else {
        &[
            &r.q[..dof],
            &r.qd[..dof],
            &r.x[..task],
            &r.xd[..task],
            &r.q_des[..task],
            &r.qd_des[..task],
            &r.tau[..dof],
        ]
    };
    for v in columns {
        for x in *v {
            write!(w, ",{x}")?;
        }
    }
    for x in &r.theta[..n_theta] {
        write!(w, ",{x}")?;
    }
    writeln!(w, ",{}", r.flags)?;
    let us = |ns: u64| ns as f64 / 1e3;
    writeln!(
        timing,
        "{},{},{:.3},{:.3},{:.3}",
        r.t,
        r.state_seq,
        us(r.lateness_ns),
        us(r.compute_ns),
        us(r.state_age_ns)
    )
}

/// Streaming tracking statistics: constant memory per run except one small record per 100 ms
/// block (for the tail of a run that ended before its planned duration).
struct TrackingAcc {
    dof: usize,
    /// Task dimension m of a task-space law (its errors are x~), 0 for a joint-space law.
    task: usize,
    planned_s: f64,
    t_first: Option<f64>,
    t_last: f64,
    n: u64,
    err_sq: [f64; MAX_DOF],
    err_max: [f64; MAX_DOF],
    /// Max |q~| from 80 % of the planned duration on (exact when the run completes).
    tail_planned: [f64; MAX_DOF],
    tau_sq: [f64; MAX_DOF],
    tau_peak: [f64; MAX_DOF],
    /// (block start, max |q~| in the block) for 100 ms blocks.
    blocks: Vec<(f64, [f64; MAX_DOF])>,
}

const BLOCK_S: f64 = 0.1;

impl TrackingAcc {
    fn new(dof: usize, task: usize, planned_s: f64) -> Self {
        let z = [0.0; MAX_DOF];
        Self {
            dof,
            task,
            planned_s,
            t_first: None,
            t_last: 0.0,
            n: 0,
            err_sq: z,
            err_max: z,
            tail_planned: z,
            tau_sq: z,
            tau_peak: z,
            blocks: Vec::new(),
        }
    }

    // Several per-joint arrays advance together: an index reads clearest.
    #[allow(clippy::needless_range_loop)]
    fn add(&mut self, r: &TraceRecord) {
        let t0 = *self.t_first.get_or_insert(r.t);
        self.t_last = r.t;
        self.n += 1;
        let block_start = t0 + ((r.t - t0) / BLOCK_S).floor() * BLOCK_S;
        if self.blocks.last().is_none_or(|b| b.0 < block_start - 1e-9) {
            self.blocks.push((block_start, [0.0; MAX_DOF]));
        }
        let in_tail = r.t >= t0 + 0.8 * self.planned_s;
        let block = &mut self.blocks.last_mut().expect("pushed above").1;
        let coords = if self.task > 0 { self.task } else { self.dof };
        for j in 0..coords {
            let e = if self.task > 0 {
                (r.x[j] - r.q_des[j]).abs()
            } else {
                (r.q[j] - r.q_des[j]).abs()
            };
            self.err_sq[j] += e * e;
            self.err_max[j] = self.err_max[j].max(e);
            block[j] = block[j].max(e);
            if in_tail {
                self.tail_planned[j] = self.tail_planned[j].max(e);
            }
        }
        for j in 0..self.dof {
            self.tau_sq[j] += r.tau[j] * r.tau[j];
            self.tau_peak[j] = self.tau_peak[j].max(r.tau[j].abs());
        }
    }

    fn finish(self) -> Tracking {
        let n = self.n.max(1) as f64;
        let t0 = self.t_first.unwrap_or(0.0);
        let ran = self.t_last - t0;
        // A completed run: the exact tail of the planned duration. An interrupted one: the last
        // 20 % of what ran, to the 100 ms block.
        let complete = ran >= self.planned_s * (1.0 - 1e-9) - 1e-9;
        let (tail_start, tail) = if complete {
            (t0 + 0.8 * self.planned_s, self.tail_planned)
        } else {
            let start = t0 + 0.8 * ran;
            let mut m = [0.0f64; MAX_DOF];
            for (_, bm) in self.blocks.iter().filter(|b| b.0 >= start - 1e-9) {
                for (mj, bj) in m.iter_mut().zip(bm).take(self.dof) {
                    *mj = mj.max(*bj);
                }
            }
            (start, m)
        };
        let d = self.dof;
        let e = if self.task > 0 { self.task } else { d };
        Tracking {
            samples: self.n,
            space: if self.task > 0 { "task" } else { "joint" },
            rms_rad: self.err_sq[..e].iter().map(|x| (x / n).sqrt()).collect(),
            tail_max_abs_rad: tail[..e].to_vec(),
            max_abs_rad: self.err_max[..e].to_vec(),
            tail_start_s: tail_start,
            tail_exact: complete,
            tau_peak_nm: self.tau_peak[..d].to_vec(),
            tau_rms_nm: self.tau_sq[..d].iter().map(|x| (x / n).sqrt()).collect(),
        }
    }
}

fn writer_loop(
    mut rx: rtrb::Consumer<TraceRecord>,
    mut file: Option<Sink>,
    dof: usize,
    task: usize,
    n_theta: usize,
    planned_s: f64,
) -> Result<Tracking> {
    let mut acc = TrackingAcc::new(dof, task, planned_s);
    loop {
        let mut got = 0;
        while let Ok(r) = rx.pop() {
            got += 1;
            acc.add(&r);
            if let Some(f) = file.as_mut() {
                // Formatting into a Vec cannot fail.
                write_row(&mut f.trace.pending, &mut f.timing.pending, &r, dof, task, n_theta)?;
                if f.due() {
                    f.hand_off()?;
                }
            }
        }
        if let Some(f) = file.as_mut().filter(|f| f.due()) {
            f.hand_off()?;
        }
        if got == 0 {
            if rx.is_abandoned() && rx.is_empty() {
                break;
            }
            std::thread::sleep(POLL);
        }
    }
    if let Some(f) = file {
        f.close()?;
    }
    Ok(acc.finish())
}

/// Cut a trailing partial row (bytes after the last '\n') off `path`; returns the bytes removed.
/// Only needed for the files of a process killed in the middle of a write(2).
pub fn trim_partial_row(path: &Path) -> std::io::Result<u64> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::OpenOptions::new().read(true).write(true).open(path)?;
    let len = f.metadata()?.len();
    // Rows are a few hundred bytes: the last newline is in the last 64 KiB unless the file is
    // garbage, in which case everything after the header-less start goes.
    let from = len.saturating_sub(64 << 10);
    f.seek(SeekFrom::Start(from))?;
    let mut tail = Vec::new();
    f.read_to_end(&mut tail)?;
    let keep = match tail.iter().rposition(|&b| b == b'\n') {
        Some(i) => from + i as u64 + 1,
        None => from,
    };
    if keep < len {
        f.set_len(keep)?;
    }
    Ok(len - keep)
}

/// What a trace.csv and timing.csv left by a run tell about it.
pub struct TraceFile {
    pub theta_names: Vec<String>,
    pub rows: u64,
    /// Gaps in the consecutive `seq` column (records dropped by a full ring).
    pub seq_gaps: u64,
    pub first_t: f64,
    pub last_t: f64,
    pub first_theta: Vec<f64>,
    pub last_theta: Vec<f64>,
    /// Rows with each [`trace_flags`] bit set, and the flags of the last row.
    pub safe_rows: u64,
    pub stale_rows: u64,
    pub clipped_rows: u64,
    pub saturated_rows: u64,
    pub rejected_rows: u64,
    /// Times the SAFE bit went from clear to set.
    pub safe_entries: u64,
    pub last_flags: u32,
    /// Periods skipped: gaps in `t` longer than 1.5 periods, in periods.
    pub missed: u64,
    pub tracking: Tracking,
    /// timing.csv columns (lateness, compute, state age), ns.
    pub lateness: Box<arm_core::stats::Histogram>,
    pub compute: Box<arm_core::stats::Histogram>,
    pub state_age: Box<arm_core::stats::Histogram>,
}

impl TraceFile {
    /// A trace with no rows.
    pub fn empty(theta_names: Vec<String>) -> Self {
        Self {
            theta_names,
            rows: 0,
            seq_gaps: 0,
            first_t: 0.0,
            last_t: 0.0,
            first_theta: Vec::new(),
            last_theta: Vec::new(),
            safe_rows: 0,
            stale_rows: 0,
            clipped_rows: 0,
            saturated_rows: 0,
            rejected_rows: 0,
            safe_entries: 0,
            last_flags: 0,
            missed: 0,
            tracking: Tracking::default(),
            lateness: Box::default(),
            compute: Box::default(),
            state_age: Box::default(),
        }
    }
}

/// Read back the trace of a run from `dir` (its tracking statistics computed exactly as the
/// writer does). A line that does not parse, or has the wrong number of columns, is an error
/// naming it.
pub fn read_back(dir: &Path, planned_s: f64, period_s: f64) -> Result<TraceFile> {
    let path = dir.join("trace.csv");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n);
    let dof = (1..=MAX_DOF).take_while(|j| col(&format!("q{j}")).is_some()).count();
    let theta_names: Vec<String> = header
        .iter()
        .filter_map(|h| h.strip_prefix("theta_").map(String::from))
        .collect();
    let n_theta = theta_names.len().min(MAX_PARAMS);
    let task = (1..=MAX_TASK)
        .take_while(|j| col(&format!("x_des{j}")).is_some())
        .count();
    let flags_col = col("flags");
    let mut acc = TrackingAcc::new(dof, task, planned_s);
    let mut tf = TraceFile::empty(theta_names);
    let (mut prev_seq, mut prev_t): (Option<u64>, Option<f64>) = (None, None);
    for (n, line) in lines.enumerate() {
        let bad = |why: String| anyhow::anyhow!("{}:{}: {why}", path.display(), n + 2);
        let v: Vec<&str> = line.split(',').collect();
        if v.len() != header.len() {
            return Err(bad(format!("{} columns, the header has {}", v.len(), header.len())));
        }
        let x = |i: usize| -> Result<f64> { v[i].parse::<f64>().map_err(|e| bad(format!("column {}: {e}", i + 1))) };
        let mut r = TraceRecord::BLANK;
        r.t = x(0)?;
        r.seq = x(1)? as u64;
        r.state_seq = x(2)? as u64;
        // The column blocks in the order write_header wrote them.
        let blocks: Vec<(&mut [f64], usize)> = if task == 0 {
            vec![
                (&mut r.q[..], dof),
                (&mut r.qd[..], dof),
                (&mut r.q_des[..], dof),
                (&mut r.qd_des[..], dof),
                (&mut r.tau[..], dof),
            ]
        } else {
            vec![
                (&mut r.q[..], dof),
                (&mut r.qd[..], dof),
                (&mut r.x[..], task),
                (&mut r.xd[..], task),
                (&mut r.q_des[..], task),
                (&mut r.qd_des[..], task),
                (&mut r.tau[..], dof),
            ]
        };
        let mut c = 3;
        for (dst, len) in blocks {
            for d in dst.iter_mut().take(len) {
                *d = x(c)?;
                c += 1;
            }
        }
        for (j, d) in r.theta.iter_mut().take(n_theta).enumerate() {
            *d = x(c + j)?;
        }
        r.flags = match flags_col {
            Some(c) => v[c].parse().map_err(|e| bad(format!("flags: {e}")))?,
            None => 0,
        };
        acc.add(&r);
        if tf.rows == 0 {
            tf.first_t = r.t;
            tf.first_theta = r.theta[..n_theta].to_vec();
        }
        if prev_seq.is_some_and(|p| r.seq != p + 1) {
            tf.seq_gaps += 1;
        }
        if let Some(pt) = prev_t {
            let periods = ((r.t - pt) / period_s).round();
            if periods > 1.0 {
                tf.missed += periods as u64 - 1;
            }
        }
        let f = r.flags;
        let has = |b: u32| u64::from(f & b != 0);
        tf.safe_rows += has(trace_flags::SAFE);
        tf.stale_rows += has(trace_flags::STALE);
        tf.clipped_rows += has(trace_flags::CLIPPED);
        tf.saturated_rows += has(trace_flags::SATURATED);
        tf.rejected_rows += has(trace_flags::REJECTED);
        if f & trace_flags::SAFE != 0 && (tf.rows == 0 || tf.last_flags & trace_flags::SAFE == 0) {
            tf.safe_entries += 1;
        }
        tf.last_flags = f;
        tf.last_t = r.t;
        tf.last_theta = r.theta[..n_theta].to_vec();
        tf.rows += 1;
        prev_seq = Some(r.seq);
        prev_t = Some(r.t);
    }
    tf.tracking = acc.finish();
    // timing.csv: t, state_seq, lateness_us, compute_us, state_age_us.
    let tpath = dir.join("timing.csv");
    if let Ok(timing) = std::fs::read_to_string(&tpath) {
        for line in timing.lines().skip(1) {
            let v: Vec<f64> = line.split(',').filter_map(|x| x.parse().ok()).collect();
            if let [_, _, late, comp, age] = v[..] {
                let ns = |us: f64| (us * 1e3).max(0.0) as u64;
                tf.lateness.record(ns(late));
                tf.compute.record(ns(comp));
                tf.state_age.record(ns(age));
            }
        }
    }
    Ok(tf)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(t: f64, e: f64) -> TraceRecord {
        let mut q = [0.0; MAX_DOF];
        q[0] = e;
        TraceRecord {
            t,
            seq: 0,
            state_seq: 0,
            q,
            qd: [0.0; MAX_DOF],
            q_des: [0.0; MAX_DOF],
            qd_des: [0.0; MAX_DOF],
            x: [0.0; MAX_TASK],
            xd: [0.0; MAX_TASK],
            tau: q,
            theta: [0.0; MAX_PARAMS],
            lateness_ns: 0,
            compute_ns: 0,
            state_age_ns: 0,
            flags: 0,
        }
    }

    #[test]
    fn tail_is_the_last_fifth_and_every_record_is_written() {
        let dir = std::env::temp_dir().join(format!("armctl-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut r = Recorder::start(Some(&dir), 1, 0, &["m".into()], true, 10.0).unwrap();
        // error 1.0 for t < 8, 0.01 afterwards; 3 x the ring capacity to exercise blocking.
        let n = 3 * RING_CAPACITY;
        for k in 0..n {
            let t = 10.0 * k as f64 / (n - 1) as f64;
            r.push(rec(t, if t < 7.99 { 1.0 } else { 0.01 }));
        }
        let (tr, dropped) = r.finish().unwrap();
        assert_eq!(dropped, 0);
        assert_eq!(tr.samples, n as u64);
        assert!((tr.tail_start_s - 8.0).abs() < 1e-9);
        assert_eq!(tr.tail_max_abs_rad, vec![0.01]);
        assert_eq!(tr.max_abs_rad, vec![1.0]);
        let text = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
        assert_eq!(text.lines().count(), n + 1);
        assert!(text.starts_with("t,seq,state_seq,q1,qd1,q_des1,qd_des1,tau1,theta_m,flags\n"));
        assert_eq!(
            std::fs::read_to_string(dir.join("timing.csv")).unwrap().lines().count(),
            n + 1
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn interrupted_run_takes_the_tail_of_what_ran() {
        // Planned 20 s, stopped at 10 s: tail = from 8 s, to the 100 ms block.
        let mut r = Recorder::start(None, 1, 0, &[], true, 20.0).unwrap();
        for k in 0..=10_000 {
            let t = k as f64 * 1e-3;
            r.push(rec(t, if t < 7.95 { 1.0 } else { 0.01 }));
        }
        let (tr, _) = r.finish().unwrap();
        assert!(!tr.tail_exact);
        assert!((tr.tail_start_s - 8.0).abs() < 1e-9);
        assert_eq!(tr.tail_max_abs_rad, vec![0.01]);
        assert_eq!(tr.max_abs_rad, vec![1.0]);
    }

    fn temp_dir(tag: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("armctl-rec-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Complete lines of a file and whether it ends in a newline.
    fn complete_lines(path: &Path) -> (usize, bool) {
        let b = std::fs::read(path).unwrap_or_default();
        (
            b.iter().filter(|&&c| c == b'\n').count(),
            b.last().is_none_or(|&c| c == b'\n'),
        )
    }

    #[test]
    fn rows_reach_the_os_while_the_run_goes_on_and_only_whole() {
        // The recorder stays alive (as in a process about to be killed): the rows pushed must
        // appear in both files without finish(), each one complete. A buffered writer that
        // flushes only at the end leaves both files empty here.
        let dir = temp_dir("handoff");
        let mut r = Recorder::start(Some(&dir), 2, 0, &["m1".into(), "m2".into()], false, 10.0).unwrap();
        for k in 0..300u64 {
            let mut x = rec(k as f64 * 1e-3, 0.1);
            x.seq = k;
            x.flags = trace_flags::SAFE | trace_flags::CLIPPED;
            r.push(x);
        }
        let deadline = std::time::Instant::now() + Duration::from_secs(20);
        let (trace, timing) = (dir.join("trace.csv"), dir.join("timing.csv"));
        loop {
            let (a, b) = (complete_lines(&trace), complete_lines(&timing));
            assert!(a.1 && b.1, "a file ends in a partial row: {a:?} {b:?}");
            if a.0 == 301 && b.0 == 301 {
                break;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "rows not handed to the OS: {a:?} {b:?}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        let text = std::fs::read_to_string(&trace).unwrap();
        let header = text.lines().next().unwrap();
        assert!(header.ends_with(",theta_m1,theta_m2,flags"), "{header}");
        let cols = header.split(',').count();
        for l in text.lines().skip(1) {
            assert_eq!(l.split(',').count(), cols, "{l}");
            assert_eq!(l.rsplit(',').next(), Some("5"), "flags column: {l}");
        }
        drop(r.finish().unwrap());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn read_back_recomputes_the_writers_statistics_and_flags() {
        // The launcher's summary of a dead controller comes from read_back: it must give the
        // numbers the writer itself computed, and count the flags.
        let dir = temp_dir("readback");
        let planned = 2.0;
        let mut r = Recorder::start(Some(&dir), 1, 0, &["m".into()], true, planned).unwrap();
        let n = 1500u64;
        for k in 0..n {
            let t = k as f64 * 1e-3;
            // 10 skipped periods after 1.0 s (a machine stall), safe for 100 ticks from 1.2 s.
            let t = if t >= 1.0 { t + 0.010 } else { t };
            let mut x = rec(t, (3.0 * t).sin());
            x.seq = k;
            x.theta[0] = 0.5 * t;
            if (1190..1290).contains(&k) {
                x.flags = trace_flags::SAFE | trace_flags::STALE;
            }
            r.push(x);
        }
        let (tr, _) = r.finish().unwrap();
        // A write cut by SIGKILL: a partial row at the end.
        use std::io::Write as _;
        std::fs::OpenOptions::new()
            .append(true)
            .open(dir.join("trace.csv"))
            .unwrap()
            .write_all(b"1.5,1500,1500,0.1")
            .unwrap();
        assert_eq!(trim_partial_row(&dir.join("trace.csv")).unwrap(), 17);
        assert_eq!(trim_partial_row(&dir.join("trace.csv")).unwrap(), 0);
        let back = read_back(&dir, planned, 1e-3).unwrap();
        assert_eq!(back.rows, n);
        assert_eq!(back.seq_gaps, 0);
        assert_eq!(back.missed, 10);
        assert_eq!((back.safe_rows, back.stale_rows, back.safe_entries), (100, 100, 1));
        assert_eq!(back.last_flags, 0);
        assert_eq!(back.first_theta, vec![0.0]);
        assert!((back.last_theta[0] - 0.5 * back.last_t).abs() < 1e-12);
        assert_eq!(back.lateness.count(), n);
        // Same statistics as the writer's (the CSV holds every f64 exactly: shortest round trip).
        assert_eq!(back.tracking.samples, tr.samples);
        assert_eq!(back.tracking.rms_rad, tr.rms_rad);
        assert_eq!(back.tracking.tail_max_abs_rad, tr.tail_max_abs_rad);
        assert_eq!(back.tracking.tail_exact, tr.tail_exact);
        assert_eq!(back.tracking.tau_peak_nm, tr.tau_peak_nm);
        // A malformed row is named, not skipped.
        std::fs::OpenOptions::new()
            .append(true)
            .open(dir.join("trace.csv"))
            .unwrap()
            .write_all(b"1,2,3\n")
            .unwrap();
        let e = read_back(&dir, planned, 1e-3).err().unwrap().to_string();
        assert!(e.contains(&format!("trace.csv:{}: 3 columns", n + 2)), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
