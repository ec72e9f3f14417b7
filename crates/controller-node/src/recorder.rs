//! Per-tick recording off the real-time thread. The loop pushes a fixed-size record into a
//! wait-free SPSC ring (rtrb); a writer thread formats `trace.csv` (control signals: in lockstep
//! identical bit for bit between runs) and `timing.csv` (per-tick wall-clock timing), and
//! accumulates the tracking statistics. Real-time mode never blocks on a full ring (the record is dropped and counted);
//! lockstep waits for space, so a lockstep trace is always complete.

use anyhow::{Context, Result};
use msgs::{MAX_DOF, MAX_PARAMS};
use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::thread::JoinHandle;
use std::time::Duration;

const RING_CAPACITY: usize = 1 << 14;

/// One controller tick, as recorded.
#[derive(Debug, Clone, Copy)]
pub struct TraceRecord {
    pub t: f64,
    /// Tick number (= the seq of the command sent): consecutive, so a lost record shows.
    pub seq: u64,
    pub state_seq: u64,
    pub q: [f64; MAX_DOF],
    pub qd: [f64; MAX_DOF],
    pub q_des: [f64; MAX_DOF],
    pub qd_des: [f64; MAX_DOF],
    pub tau: [f64; MAX_DOF],
    pub theta: [f64; MAX_PARAMS],
    pub lateness_ns: u64,
    pub compute_ns: u64,
    pub state_age_ns: u64,
}

/// Tracking statistics over the whole run; the tail is the last 20 % of its duration.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Tracking {
    pub samples: u64,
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
    pub fn start(
        out: Option<&Path>,
        dof: usize,
        theta_names: &[String],
        blocking: bool,
        planned_s: f64,
    ) -> Result<Self> {
        let (mut producer, mut consumer) = rtrb::RingBuffer::new(RING_CAPACITY);
        // Touch every slot now: the loop then never page-faults on a fresh slot during the first
        // seconds of a run (the ring is ~16 MB), and the resident size is flat from the start.
        let blank = TraceRecord {
            t: 0.0,
            seq: 0,
            state_seq: 0,
            q: [0.0; MAX_DOF],
            qd: [0.0; MAX_DOF],
            q_des: [0.0; MAX_DOF],
            qd_des: [0.0; MAX_DOF],
            tau: [0.0; MAX_DOF],
            theta: [0.0; MAX_PARAMS],
            lateness_ns: 0,
            compute_ns: 0,
            state_age_ns: 0,
        };
        while producer.push(blank).is_ok() {}
        while consumer.pop().is_ok() {}
        let create = |dir: &Path, name: &str| -> Result<BufWriter<File>> {
            let path = dir.join(name);
            let f = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
            Ok(BufWriter::with_capacity(1 << 20, f))
        };
        let file = match out {
            Some(dir) => {
                let (mut trace, mut timing) = (create(dir, "trace.csv")?, create(dir, "timing.csv")?);
                write_header(&mut trace, dof, theta_names)?;
                writeln!(timing, "t,state_seq,lateness_us,compute_us,state_age_us")?;
                Some((trace, timing))
            }
            None => None,
        };
        let n_theta = theta_names.len();
        let writer = std::thread::Builder::new()
            .name("trace-writer".into())
            .spawn(move || writer_loop(consumer, file, dof, n_theta, planned_s))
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

fn write_header(w: &mut impl Write, dof: usize, theta_names: &[String]) -> std::io::Result<()> {
    write!(w, "t,seq,state_seq")?;
    for prefix in ["q", "qd", "q_des", "qd_des", "tau"] {
        for j in 1..=dof {
            write!(w, ",{prefix}{j}")?;
        }
    }
    for n in theta_names {
        write!(w, ",theta_{n}")?;
    }
    writeln!(w)
}

fn write_row(
    w: &mut impl Write,
    timing: &mut impl Write,
    r: &TraceRecord,
    dof: usize,
    n_theta: usize,
) -> std::io::Result<()> {
    write!(w, "{},{},{}", r.t, r.seq, r.state_seq)?;
    for v in [&r.q, &r.qd, &r.q_des, &r.qd_des, &r.tau] {
        for x in &v[..dof] {
            write!(w, ",{x}")?;
        }
    }
    for x in &r.theta[..n_theta] {
        write!(w, ",{x}")?;
    }
    writeln!(w)?;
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
    fn new(dof: usize, planned_s: f64) -> Self {
        let z = [0.0; MAX_DOF];
        Self {
            dof,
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
        for j in 0..self.dof {
            let e = (r.q[j] - r.q_des[j]).abs();
            self.err_sq[j] += e * e;
            self.err_max[j] = self.err_max[j].max(e);
            block[j] = block[j].max(e);
            if in_tail {
                self.tail_planned[j] = self.tail_planned[j].max(e);
            }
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
        Tracking {
            samples: self.n,
            rms_rad: self.err_sq[..d].iter().map(|x| (x / n).sqrt()).collect(),
            tail_max_abs_rad: tail[..d].to_vec(),
            max_abs_rad: self.err_max[..d].to_vec(),
            tail_start_s: tail_start,
            tail_exact: complete,
            tau_peak_nm: self.tau_peak[..d].to_vec(),
            tau_rms_nm: self.tau_sq[..d].iter().map(|x| (x / n).sqrt()).collect(),
        }
    }
}

fn writer_loop(
    mut rx: rtrb::Consumer<TraceRecord>,
    mut file: Option<(BufWriter<File>, BufWriter<File>)>,
    dof: usize,
    n_theta: usize,
    planned_s: f64,
) -> Result<Tracking> {
    let mut acc = TrackingAcc::new(dof, planned_s);
    loop {
        let mut got = 0;
        while let Ok(r) = rx.pop() {
            got += 1;
            acc.add(&r);
            if let Some((w, tw)) = file.as_mut() {
                write_row(w, tw, &r, dof, n_theta).context("writing trace.csv / timing.csv")?;
            }
        }
        if got == 0 {
            if rx.is_abandoned() && rx.is_empty() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    if let Some((trace, timing)) = file {
        for (mut w, name) in [(trace, "trace.csv"), (timing, "timing.csv")] {
            w.flush().with_context(|| format!("flushing {name}"))?;
            w.into_inner()
                .map_err(|e| e.into_error())
                .with_context(|| format!("closing {name}"))?
                .sync_all()
                .ok();
        }
    }
    Ok(acc.finish())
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
            tau: q,
            theta: [0.0; MAX_PARAMS],
            lateness_ns: 0,
            compute_ns: 0,
            state_age_ns: 0,
        }
    }

    #[test]
    fn tail_is_the_last_fifth_and_every_record_is_written() {
        let dir = std::env::temp_dir().join(format!("armctl-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut r = Recorder::start(Some(&dir), 1, &["m".into()], true, 10.0).unwrap();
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
        assert!(text.starts_with("t,seq,state_seq,q1,qd1,q_des1,qd_des1,tau1,theta_m\n"));
        assert_eq!(
            std::fs::read_to_string(dir.join("timing.csv")).unwrap().lines().count(),
            n + 1
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn interrupted_run_takes_the_tail_of_what_ran() {
        // Planned 20 s, stopped at 10 s: tail = from 8 s, to the 100 ms block.
        let mut r = Recorder::start(None, 1, &[], true, 20.0).unwrap();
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
}
