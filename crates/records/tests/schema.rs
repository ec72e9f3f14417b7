//! The schema against files real runs wrote (tests/data: summary.json of a real-time run with
//! safety events and of a lockstep task-space run, the first rows of their traces).

use records::csv::Reader;
use records::{Layout, RunSummary, Space, Summary, TimingRow, TraceRow};
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("records-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn real_summaries_round_trip_field_for_field() {
    for name in ["summary_realtime.json", "summary_task_lockstep.json"] {
        let text = std::fs::read_to_string(data(name)).unwrap();
        let s: Summary = serde_json::from_str(&text).unwrap();
        // Same text as the controller wrote: every field, in its order, with its value.
        assert_eq!(serde_json::to_string_pretty(&s).unwrap() + "\n", text, "{name}");
        match RunSummary::read(&data(name)).unwrap() {
            RunSummary::Full(back) => assert_eq!(*back, s),
            other => panic!("{name} read as {other:?}"),
        }
    }
    let rt: Summary = records::read_json(&data("summary_realtime.json")).unwrap();
    assert_eq!(rt.mode, "realtime");
    assert!(
        rt.safety.events.iter().any(|e| e.kind == "safe"),
        "{:?}",
        rt.safety.events
    );
    assert!(rt.stalls.is_some() && rt.timing.plant_lateness_us.is_some());
    assert_eq!(rt.tracking.space, Space::Joint);
    let task: Summary = records::read_json(&data("summary_task_lockstep.json")).unwrap();
    assert_eq!(task.tracking.space, Space::Task);
    assert_eq!(task.tracking.rms_rad.len(), 3);
}

#[test]
fn a_summary_that_does_not_fit_names_the_place_and_the_field() {
    let text = std::fs::read_to_string(data("summary_realtime.json")).unwrap();
    let p = temp("bad_summary.json");
    std::fs::write(&p, text.replacen("\"ticks\": ", "\"ticks\": \"many\", \"x\": ", 1)).unwrap();
    let e = RunSummary::read(&p).unwrap_err().to_string();
    let line = text.lines().position(|l| l.contains("\"ticks\"")).unwrap() + 1;
    assert!(e.starts_with(&format!("{}:{line}:", p.display())), "{e}");
    assert!(e.contains("invalid type: string \"many\", expected u64"), "{e}");
    std::fs::write(&p, text.replacen("\"ticks\"", "\"tocks\"", 1)).unwrap();
    let e = RunSummary::read(&p).unwrap_err().to_string();
    assert!(e.contains("missing field `ticks`"), "{e}");
}

#[test]
fn non_finite_values_read_back_as_nan() {
    let mut s: Summary = records::read_json(&data("summary_task_lockstep.json")).unwrap();
    s.estimates.final_ = vec![f64::NAN, 1.0];
    s.speed_vs_realtime = f64::INFINITY;
    let p = temp("nan_summary.json");
    std::fs::write(&p, serde_json::to_string_pretty(&s).unwrap()).unwrap();
    let back: Summary = records::read_json(&p).unwrap();
    assert!(back.estimates.final_[0].is_nan() && back.estimates.final_[1] == 1.0);
    assert!(back.speed_vs_realtime.is_nan());
}

/// Read a CSV, write its rows again through the same table: the same bytes.
fn rewrite<R: records::Row>(path: &Path) -> (Layout, Vec<R>, String) {
    let (layout, rows) = Reader::<R>::read_all(path).unwrap();
    let mut out = Vec::new();
    out.extend_from_slice(layout.header::<R>().as_bytes());
    out.push(b'\n');
    for r in &rows {
        layout.write_row(&mut out, r).unwrap();
    }
    (layout, rows, String::from_utf8(out).unwrap())
}

#[test]
fn real_traces_read_and_write_back_byte_for_byte() {
    let (l, rows, text) = rewrite::<TraceRow>(&data("trace_joint.csv"));
    assert_eq!(text, std::fs::read_to_string(data("trace_joint.csv")).unwrap());
    assert_eq!(
        (l.dof, l.task, l.theta.as_slice()),
        (2, 0, &["m1".to_string(), "m2".into()][..])
    );
    assert_eq!(rows.len(), 40);
    assert!(rows.windows(2).all(|w| w[1].seq == w[0].seq + 1));
    // q~ = q - q_d of a joint-space law.
    let r = &rows[10];
    let e: Vec<f64> = r.error().collect();
    assert_eq!(e, vec![r.q[0] - r.q_des[0], r.q[1] - r.q_des[1]]);

    let (l, rows, text) = rewrite::<TraceRow>(&data("trace_task.csv"));
    assert_eq!(text, std::fs::read_to_string(data("trace_task.csv")).unwrap());
    assert_eq!((l.dof, l.task, l.theta.len()), (3, 3, 0));
    let r = &rows[10];
    assert!(r.q_des.is_empty() && r.x_des.len() == 3);
    let e: Vec<f64> = r.error().collect();
    assert_eq!(e, vec![r.x[0] - r.x_des[0], r.x[1] - r.x_des[1], r.x[2] - r.x_des[2]]);

    let (_, rows, text) = rewrite::<TimingRow>(&data("timing.csv"));
    assert_eq!(text, std::fs::read_to_string(data("timing.csv")).unwrap());
    assert!(rows.iter().all(|r| r.lateness_us >= 0.0 && r.compute_us > 0.0));
}

#[test]
fn headers_are_those_of_the_existing_files() {
    let joint = Layout {
        dof: 1,
        task: 0,
        theta: vec!["m".into()],
    };
    assert_eq!(
        joint.header::<TraceRow>(),
        "t,seq,state_seq,q1,qd1,q_des1,qd_des1,tau1,theta_m,flags"
    );
    let task = Layout {
        dof: 2,
        task: 1,
        theta: vec![],
    };
    assert_eq!(
        task.header::<TraceRow>(),
        "t,seq,state_seq,q1,q2,qd1,qd2,x1,xd1,x_des1,xd_des1,tau1,tau2,flags"
    );
    assert_eq!(
        Layout::default().header::<TimingRow>(),
        "t,state_seq,lateness_us,compute_us,state_age_us"
    );
    for l in [joint, task] {
        assert_eq!(Layout::from_header::<TraceRow>(&l.header::<TraceRow>()).unwrap(), l);
    }
}

#[test]
fn bad_csv_names_file_line_and_column() {
    let good = std::fs::read_to_string(data("trace_joint.csv")).unwrap();
    let p = temp("bad_trace.csv");
    // Row 3 (line 4): q2 is not a number.
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let mut cells: Vec<&str> = lines[3].split(',').collect();
    cells[4] = "abc";
    lines[3] = cells.join(",");
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    let e = Reader::<TraceRow>::open(&p)
        .unwrap()
        .find_map(Result::err)
        .unwrap()
        .to_string();
    assert_eq!(
        e,
        format!("{}:4: column q2: invalid float literal: \"abc\"", p.display())
    );
    // A short row.
    std::fs::write(&p, format!("{}\n1,2,3\n", good.lines().next().unwrap())).unwrap();
    let e = Reader::<TraceRow>::read_all(&p).unwrap_err().to_string();
    assert_eq!(e, format!("{}:2: 3 columns, the header has 16", p.display()));
    // flags is a u32: a negative one is named.
    let last = good.lines().nth(1).unwrap();
    std::fs::write(
        &p,
        format!(
            "{}\n{},-1\n",
            good.lines().next().unwrap(),
            &last[..last.rfind(',').unwrap()]
        ),
    )
    .unwrap();
    let e = Reader::<TraceRow>::read_all(&p).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}:2: column flags: ", p.display())), "{e}");
    // A header that is not a trace's.
    std::fs::write(&p, "t,seq,state_seq,q1,qd1,tau1,q_des1,qd_des1,flags\n").unwrap();
    let e = Reader::<TraceRow>::open(&p).err().unwrap().to_string();
    assert_eq!(e, format!("{}:1: column 6 (tau1): expected q_des1", p.display()));
    std::fs::write(&p, "").unwrap();
    let e = Reader::<TraceRow>::open(&p).err().unwrap().to_string();
    assert!(e.contains(":1: empty file"), "{e}");
}

#[test]
fn run_dir_gives_summary_and_rows() {
    let d = temp("rundir");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::copy(data("summary_realtime.json"), d.join("summary.json")).unwrap();
    std::fs::copy(data("trace_joint.csv"), d.join("trace.csv")).unwrap();
    std::fs::copy(data("timing.csv"), d.join("timing.csv")).unwrap();
    let run = records::RunDir::open(&d).unwrap();
    assert_eq!(run.summary.mode(), "realtime");
    assert!(run.summary.recovered().is_none() && run.summary.full().is_some());
    assert_eq!(run.trace_rows().unwrap().1.len(), 40);
    assert_eq!(run.timing_rows().unwrap().len(), 40);
    let e = records::RunDir::open(&d.join("nothing")).unwrap_err().to_string();
    assert!(e.contains("summary.json"), "{e}");
}

#[test]
fn a_file_that_is_not_json_says_so_with_its_place() {
    let p = temp("not_json.json");
    std::fs::write(&p, "{\"ticks\": 12").unwrap();
    let e = RunSummary::read(&p).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}:1:", p.display())) && e.contains(": not valid JSON: "),
        "{e}"
    );
}
