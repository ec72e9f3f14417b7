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
use records::csv::Reader;
use records::{Layout, TimingRow, TraceRow, Tracking};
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

/// Bits of the `flags` column of trace.csv (in the record schema).
pub use records::trace_flags;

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

pub struct Recorder {
    mode: Mode,
    blocking: bool,
    pub dropped: u64,
}

/// Where the records are turned into rows and statistics: a writer thread behind a wait-free
/// ring (the nodes: the tick never formats or writes), or the caller's own thread (the
/// in-process engine, which has no deadline to keep and no other thread to hand off to).
enum Mode {
    Thread {
        producer: rtrb::Producer<TraceRecord>,
        writer: JoinHandle<Result<Tracking>>,
    },
    Inline {
        writer: Box<Writer>,
        /// The first write error, returned by `finish`.
        error: Option<anyhow::Error>,
    },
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
        let w = Writer::new(out, dof, task, theta_names, planned_s)?;
        let writer = std::thread::Builder::new()
            .name("trace-writer".into())
            .spawn(move || writer_loop(consumer, w))
            .context("cannot start the trace writer thread")?;
        Ok(Self {
            mode: Mode::Thread { producer, writer },
            blocking,
            dropped: 0,
        })
    }

    /// The same rows and statistics on the calling thread: no ring, no writer thread (the
    /// in-process engine). Without `out` nothing is formatted, only the statistics kept.
    pub fn inline(out: Option<&Path>, dof: usize, task: usize, theta_names: &[String], planned_s: f64) -> Result<Self> {
        Ok(Self {
            mode: Mode::Inline {
                writer: Box::new(Writer::new(out, dof, task, theta_names, planned_s)?),
                error: None,
            },
            blocking: true,
            dropped: 0,
        })
    }

    /// Hand a record to the writer: never allocates; blocks only in lockstep.
    #[inline]
    pub fn push(&mut self, rec: TraceRecord) {
        let producer = match &mut self.mode {
            Mode::Thread { producer, .. } => producer,
            Mode::Inline { writer, error } => {
                if let Err(e) = writer.record(&rec) {
                    error.get_or_insert(e);
                }
                return;
            }
        };
        let mut rec = rec;
        loop {
            match producer.push(rec) {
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
        let t = match self.mode {
            Mode::Thread { producer, writer } => {
                drop(producer);
                writer
                    .join()
                    .map_err(|_| anyhow::anyhow!("trace writer thread panicked"))??
            }
            Mode::Inline { writer, error } => {
                if let Some(e) = error {
                    return Err(e);
                }
                writer.finish()?
            }
        };
        Ok((t, dropped))
    }
}

/// Records to rows: the statistics always, trace.csv and timing.csv with a run directory.
struct Writer {
    acc: TrackingAcc,
    file: Option<Sink>,
    layout: Layout,
    row: TraceRow,
    timing: TimingRow,
}

impl Writer {
    fn new(out: Option<&Path>, dof: usize, task: usize, theta_names: &[String], planned_s: f64) -> Result<Self> {
        let layout = Layout {
            dof,
            task,
            theta: theta_names.to_vec(),
        };
        let file = match out {
            Some(dir) => {
                let mut sink = Sink::create(dir)?;
                writeln!(sink.trace.pending, "{}", layout.header::<TraceRow>())?;
                writeln!(sink.timing.pending, "{}", layout.header::<TimingRow>())?;
                sink.hand_off()?;
                Some(sink)
            }
            None => None,
        };
        Ok(Self {
            acc: TrackingAcc::new(dof, task, planned_s),
            file,
            layout,
            row: TraceRow::default(),
            timing: TimingRow::default(),
        })
    }

    #[inline]
    fn record(&mut self, r: &TraceRecord) -> Result<()> {
        fill(&mut self.row, &mut self.timing, r, &self.layout);
        self.acc.add(&self.row);
        if let Some(f) = self.file.as_mut() {
            // Formatting into a Vec cannot fail.
            self.layout.write_row(&mut f.trace.pending, &self.row)?;
            self.layout.write_row(&mut f.timing.pending, &self.timing)?;
            if f.due() {
                f.hand_off()?;
            }
        }
        Ok(())
    }

    fn finish(self) -> Result<Tracking> {
        if let Some(f) = self.file {
            f.close()?;
        }
        Ok(self.acc.finish())
    }
}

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

/// The rows of a record: its fixed arrays cut to the run's widths. No allocation once the
/// rows' vectors have grown to those widths (the writer reuses one pair of rows).
fn fill(row: &mut TraceRow, timing: &mut TimingRow, r: &TraceRecord, l: &Layout) {
    fn set(v: &mut Vec<f64>, x: &[f64]) {
        v.clear();
        v.extend_from_slice(x);
    }
    let (n, m) = (l.dof, l.task);
    row.t = r.t;
    row.seq = r.seq;
    row.state_seq = r.state_seq;
    set(&mut row.q, &r.q[..n]);
    set(&mut row.qd, &r.qd[..n]);
    if m == 0 {
        set(&mut row.q_des, &r.q_des[..n]);
        set(&mut row.qd_des, &r.qd_des[..n]);
    } else {
        // A task-space law's reference x_d, x_d' travels in the record's q_des, qd_des.
        set(&mut row.x, &r.x[..m]);
        set(&mut row.xd, &r.xd[..m]);
        set(&mut row.x_des, &r.q_des[..m]);
        set(&mut row.xd_des, &r.qd_des[..m]);
    }
    set(&mut row.tau, &r.tau[..n]);
    set(&mut row.theta, &r.theta[..l.theta.len()]);
    row.flags = r.flags;
    let us = |ns: u64| ns as f64 / 1e3;
    timing.t = r.t;
    timing.state_seq = r.state_seq;
    timing.lateness_us = us(r.lateness_ns);
    timing.compute_us = us(r.compute_ns);
    timing.state_age_us = us(r.state_age_ns);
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
            // Every block of the planned run up front: a run that keeps to its plan never grows
            // this on the loop's thread (the in-process engine records there).
            blocks: Vec::with_capacity(((planned_s / BLOCK_S).max(0.0) as usize).min(1 << 20) + 2),
        }
    }

    // Several per-joint arrays advance together: an index reads clearest.
    #[allow(clippy::needless_range_loop)]
    fn add(&mut self, r: &TraceRow) {
        let t0 = *self.t_first.get_or_insert(r.t);
        self.t_last = r.t;
        self.n += 1;
        let block_start = t0 + ((r.t - t0) / BLOCK_S).floor() * BLOCK_S;
        if self.blocks.last().is_none_or(|b| b.0 < block_start - 1e-9) {
            self.blocks.push((block_start, [0.0; MAX_DOF]));
        }
        let in_tail = r.t >= t0 + 0.8 * self.planned_s;
        let block = &mut self.blocks.last_mut().expect("pushed above").1;
        // x~ of a task-space law, q~ otherwise.
        for (j, e) in r.error().enumerate() {
            let e = e.abs();
            self.err_sq[j] += e * e;
            self.err_max[j] = self.err_max[j].max(e);
            block[j] = block[j].max(e);
            if in_tail {
                self.tail_planned[j] = self.tail_planned[j].max(e);
            }
        }
        for (j, tau) in r.tau.iter().enumerate() {
            self.tau_sq[j] += tau * tau;
            self.tau_peak[j] = self.tau_peak[j].max(tau.abs());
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
            space: if self.task > 0 {
                records::Space::Task
            } else {
                records::Space::Joint
            },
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

fn writer_loop(mut rx: rtrb::Consumer<TraceRecord>, mut w: Writer) -> Result<Tracking> {
    loop {
        let mut got = 0;
        while let Ok(r) = rx.pop() {
            got += 1;
            w.record(&r)?;
        }
        if let Some(f) = w.file.as_mut().filter(|f| f.due()) {
            f.hand_off()?;
        }
        if got == 0 {
            if rx.is_abandoned() && rx.is_empty() {
                break;
            }
            std::thread::sleep(POLL);
        }
    }
    w.finish()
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
    let trace = Reader::<TraceRow>::open(&dir.join("trace.csv"))?;
    let layout = trace.layout().clone();
    if layout.dof > MAX_DOF || layout.task > MAX_TASK || layout.theta.len() > MAX_PARAMS {
        anyhow::bail!(
            "{}:1: {} joints, {} task coordinates, {} parameters: more than {MAX_DOF}, {MAX_TASK}, {MAX_PARAMS}",
            dir.join("trace.csv").display(),
            layout.dof,
            layout.task,
            layout.theta.len()
        );
    }
    let mut acc = TrackingAcc::new(layout.dof, layout.task, planned_s);
    let mut tf = TraceFile::empty(layout.theta);
    let (mut prev_seq, mut prev_t): (Option<u64>, Option<f64>) = (None, None);
    for r in trace {
        let r = r?;
        acc.add(&r);
        if tf.rows == 0 {
            tf.first_t = r.t;
            tf.first_theta.clone_from(&r.theta);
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
        tf.rows += 1;
        prev_seq = Some(r.seq);
        prev_t = Some(r.t);
        tf.last_theta = r.theta;
    }
    tf.tracking = acc.finish();
    let tpath = dir.join("timing.csv");
    if tpath.exists() {
        let ns = |us: f64| (us * 1e3).max(0.0) as u64;
        for r in Reader::<TimingRow>::open(&tpath)? {
            let r = r?;
            tf.lateness.record(ns(r.lateness_us));
            tf.compute.record(ns(r.compute_us));
            tf.state_age.record(ns(r.state_age_us));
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
    fn inline_recording_writes_the_same_files_and_statistics_as_the_writer_thread() {
        let base = std::env::temp_dir().join(format!("armctl-rec-inline-{}", std::process::id()));
        let (a, b) = (base.join("thread"), base.join("inline"));
        for d in [&a, &b] {
            std::fs::create_dir_all(d).unwrap();
        }
        let mut threaded = Recorder::start(Some(&a), 1, 0, &["m".into()], true, 10.0).unwrap();
        let mut inline = Recorder::inline(Some(&b), 1, 0, &["m".into()], 10.0).unwrap();
        // More than a hand-off's bytes, errors that vary, a run shorter than planned.
        for k in 0..20_000u64 {
            let t = k as f64 * 1e-4;
            let mut r = rec(t, (t * 7.0).sin() / (1.0 + t));
            r.seq = k;
            r.theta[0] = t * 0.5;
            threaded.push(r);
            inline.push(r);
        }
        let (ta, _) = threaded.finish().unwrap();
        let (tb, _) = inline.finish().unwrap();
        assert_eq!(ta, tb);
        assert!(!ta.tail_exact, "a run shorter than planned");
        for f in ["trace.csv", "timing.csv"] {
            let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
            assert!(x.len() > HANDOFF_BYTES, "{f}: {} bytes", x.len());
            assert!(x == y, "{f} differs");
        }
        // Without a directory: the same statistics, nothing written.
        let mut none = Recorder::inline(None, 1, 0, &["m".into()], 10.0).unwrap();
        for k in 0..20_000u64 {
            let t = k as f64 * 1e-4;
            let mut r = rec(t, (t * 7.0).sin() / (1.0 + t));
            r.seq = k;
            none.push(r);
        }
        assert_eq!(none.finish().unwrap().0, ta);
        let _ = std::fs::remove_dir_all(&base);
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
