//! Drawing the model: panes, charts and tables (ratatui). Pure: a frame, the model and the view
//! state in; nothing read from anywhere else, so the headless renderer and the tests see exactly
//! what a terminal would.

use super::model::{describe, reason, Model, WINDOW_S};
use msgs::{LatencySummary, MAX_PARAMS};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Borders, Chart, Dataset, GraphType, Paragraph, Row, Table, Tabs, Wrap};
use ratatui::Frame;

/// The panes, switched with Tab or 1..4.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pane {
    Overview,
    Estimates,
    Timing,
    Events,
}

impl Pane {
    pub const ALL: [Pane; 4] = [Pane::Overview, Pane::Estimates, Pane::Timing, Pane::Events];
    fn title(self) -> &'static str {
        match self {
            Pane::Overview => "1 overview",
            Pane::Estimates => "2 estimates",
            Pane::Timing => "3 timing",
            Pane::Events => "4 events",
        }
    }
    pub fn next(self) -> Pane {
        let i = Pane::ALL.iter().position(|p| *p == self).unwrap_or(0);
        Pane::ALL[(i + 1) % Pane::ALL.len()]
    }
}

/// What the viewer chose and where the data comes from, in words.
#[derive(Debug, Clone)]
pub struct View {
    pub pane: Pane,
    pub paused: bool,
    /// The source and its state: "local instance X: attached", "file run.mcap 3.2 / 10.0 s x1".
    pub source: String,
    /// The keys of this source.
    pub keys: &'static str,
    /// Machine stalls top saw itself (gaps in its own wake-ups): count and longest, ms.
    pub stalls: Option<(u64, f64)>,
}

const COLORS: [Color; 7] = [
    Color::Cyan,
    Color::Yellow,
    Color::Magenta,
    Color::Green,
    Color::LightRed,
    Color::LightBlue,
    Color::White,
];

pub fn draw(f: &mut Frame, m: &Model, v: &View) {
    let [head, tabs, body, foot] = Layout::vertical([
        Constraint::Length(2),
        Constraint::Length(1),
        Constraint::Min(8),
        Constraint::Length(1),
    ])
    .areas(f.area());
    f.render_widget(Paragraph::new(header(m, v)), head);
    let titles: Vec<&str> = Pane::ALL.iter().map(|p| p.title()).collect();
    let sel = Pane::ALL.iter().position(|p| *p == v.pane).unwrap_or(0);
    f.render_widget(
        Tabs::new(titles)
            .select(sel)
            .highlight_style(Style::new().add_modifier(Modifier::REVERSED)),
        tabs,
    );
    match v.pane {
        Pane::Overview => overview(f, m, v, body),
        Pane::Estimates => f.render_widget(estimates(m, MAX_PARAMS), body),
        Pane::Timing => f.render_widget(
            Paragraph::new(timing_lines(m, v, true))
                .wrap(Wrap { trim: false })
                .block(boxed("timing")),
            body,
        ),
        Pane::Events => f.render_widget(events(m, body.height.saturating_sub(2) as usize), body),
    }
    let paused = if v.paused { "PAUSED  " } else { "" };
    f.render_widget(Paragraph::new(format!("{paused}{}", v.keys)), foot);
}

fn boxed<'a>(title: impl Into<Line<'a>>) -> Block<'a> {
    Block::new().borders(Borders::ALL).title(title)
}

fn header(m: &Model, v: &View) -> Vec<Line<'static>> {
    let n = &m.names;
    let arm = n
        .arm
        .clone()
        .or_else(|| m.plant_info.map(|p| p.model_name().to_string()));
    let mut first = format!("armctl top | {}", v.source);
    if let Some(s) = &n.scenario {
        first.push_str(&format!(" | scenario {s}"));
    }
    let t = m.status.map_or("-".to_string(), |s| format!("{:.3} s", s.t));
    let ticks = m.timing.map_or("-".to_string(), |t| t.ticks.to_string());
    let mode = match (&n.mode, m.timing) {
        (Some(mo), _) => mo.clone(),
        (None, Some(t)) if t.lockstep != 0 => "lockstep".into(),
        (None, Some(_)) => "realtime".into(),
        (None, None) => "-".into(),
    };
    let safe = m.safe_text();
    let safe_style = if safe.starts_with("SAFE") {
        Style::new().fg(Color::Red).add_modifier(Modifier::BOLD)
    } else {
        Style::new().fg(Color::Green)
    };
    vec![
        Line::from(first),
        Line::from(vec![
            Span::raw(format!(
                "law {} on {} ({mode}) | t = {t} | ticks {ticks} | safety: ",
                m.law_name(),
                arm.unwrap_or_else(|| "-".into())
            )),
            Span::styled(safe, safe_style),
        ]),
    ]
}

fn overview(f: &mut Frame, m: &Model, v: &View, area: Rect) {
    let [left, right] = Layout::horizontal([Constraint::Percentage(58), Constraint::Percentage(42)]).areas(area);
    let [e, t] = Layout::vertical([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(left);
    let task = m.task_space();
    let (err_title, err_unit) = if task {
        ("tracking error x~", "m|rad")
    } else {
        ("tracking error q~", "rad")
    };
    let names: Vec<String> = (0..m.err.joints.len()).map(|i| m.names.coord(i, task)).collect();
    chart(f, e, format!("{err_title} [{err_unit}]"), &m.err, &names, m);
    let joints: Vec<String> = (0..m.tau.joints.len()).map(|i| m.names.joint(i)).collect();
    chart(f, t, "torque tau [N m]", &m.tau, &joints, m);
    let rows = area.height as usize;
    let [est, tim, ev] =
        Layout::vertical([Constraint::Percentage(40), Constraint::Length(12), Constraint::Min(4)]).areas(right);
    f.render_widget(estimates(m, rows), est);
    f.render_widget(
        Paragraph::new(timing_lines(m, v, false))
            .wrap(Wrap { trim: false })
            .block(boxed("loop timing")),
        tim,
    );
    f.render_widget(events(m, ev.height.saturating_sub(3) as usize), ev);
}

fn chart(f: &mut Frame, area: Rect, title: impl Into<String>, s: &super::model::Series, names: &[String], m: &Model) {
    let data: Vec<Vec<(f64, f64)>> = s.joints.iter().map(|d| d.iter().copied().collect()).collect();
    let sets: Vec<Dataset> = data
        .iter()
        .enumerate()
        .map(|(i, d)| {
            Dataset::default()
                .name(names.get(i).cloned().unwrap_or_default())
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(COLORS[i % COLORS.len()]))
                .data(d)
        })
        .collect();
    let t1 = m.status.map_or(WINDOW_S, |st| st.t.max(WINDOW_S));
    let t0 = t1 - WINDOW_S;
    let (lo, hi) = s.range().unwrap_or((-1.0, 1.0));
    // A flat line still gets a band around it.
    let pad = ((hi - lo) * 0.05).max(hi.abs().max(lo.abs()) * 1e-3).max(1e-12);
    let (lo, hi) = (lo - pad, hi + pad);
    let ch = Chart::new(sets)
        .block(boxed(title.into()))
        .x_axis(
            Axis::default()
                .bounds([t0, t1])
                .labels([format!("{t0:.1}"), format!("{t1:.1} s")]),
        )
        .y_axis(
            Axis::default()
                .bounds([lo, hi])
                .labels([format!("{lo:.2e}"), format!("{hi:.2e}")]),
        );
    f.render_widget(ch, area);
}

fn estimates(m: &Model, max_rows: usize) -> Table<'static> {
    let n = m.status.map_or(0, |s| (s.n_estimates as usize).min(MAX_PARAMS));
    let mut rows: Vec<Row> = Vec::new();
    if let Some(s) = m.status {
        for i in 0..n.min(max_rows) {
            let v = s.theta_hat[i];
            let (truth, err) = match m.names.truth(i) {
                Some(tr) => (format!("{tr:.4}"), format!("{:+.4}", v - tr)),
                None => ("-".into(), "-".into()),
            };
            rows.push(Row::new(vec![m.names.param(i), format!("{v:.4}"), truth, err]));
        }
    }
    let title = if m.status.is_none() {
        "estimates theta^ (no status yet)".to_string()
    } else if n == 0 {
        "estimates theta^ (none: the law adapts no parameter)".to_string()
    } else if n > max_rows {
        format!("estimates theta^ ({max_rows} of {n}; pane 2 shows all)")
    } else {
        format!("estimates theta^ ({n})")
    };
    Table::new(
        rows,
        [
            Constraint::Min(12),
            Constraint::Length(11),
            Constraint::Length(11),
            Constraint::Length(11),
        ],
    )
    .header(Row::new(vec!["name", "estimate", "truth", "est - truth"]).style(Style::new().add_modifier(Modifier::BOLD)))
    .block(boxed(title))
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

fn lat(l: &LatencySummary) -> String {
    format!("{:.1} / {:.1} / {:.1}", us(l.p50_ns), us(l.p99_ns), us(l.max_ns))
}

fn timing_lines(m: &Model, v: &View, detail: bool) -> Vec<Line<'static>> {
    let mut out = Vec::new();
    match m.timing {
        None => out.push(Line::from("no loop timing yet")),
        Some(t) => {
            out.push(Line::from(format!(
                "p50 / p99 / max [us]    period {:.0} us",
                us(t.period_ns)
            )));
            if t.lockstep == 0 {
                out.push(Line::from(format!("lateness   {}", lat(&t.lateness))));
            } else {
                out.push(Line::from("lateness   - (lockstep)"));
            }
            out.push(Line::from(format!("compute    {}", lat(&t.compute))));
            if t.lockstep == 0 {
                out.push(Line::from(format!("state age  {}", lat(&t.state_age))));
            }
            out.push(Line::from(format!(
                "ticks {}  missed {}  stale {}",
                t.ticks, t.missed_ticks, t.stale_ticks
            )));
            if detail {
                out.push(Line::from(format!("period     {}", lat(&t.period))));
                out.push(Line::from(format!(
                    "lateness p99.9 {:.1} us, compute p99.9 {:.1} us",
                    us(t.lateness.p999_ns),
                    us(t.compute.p999_ns)
                )));
            }
        }
    }
    out.push(Line::from(match v.stalls {
        Some((n, longest)) => format!("machine stalls seen by top: {n} (longest {longest:.0} ms)"),
        None => "machine stalls: - (not measured from a file)".into(),
    }));
    if let Some(p) = m.plant_timing {
        out.push(Line::from(format!(
            "plant: sensor-to-actuation p50/p99 {:.0}/{:.0} us, rejected {}, timeouts {}",
            us(p.sensor_to_actuation.p50_ns),
            us(p.sensor_to_actuation.p99_ns),
            p.rejected_commands,
            p.timeout_periods
        )));
        if detail {
            out.push(Line::from(format!(
                "plant: states {}, commands {}, own lateness p50/p99/max {} us",
                p.states,
                p.commands,
                lat(&p.lateness)
            )));
        }
    }
    out.push(Line::from(match m.plant_info {
        None => "plant announcement: none yet".to_string(),
        Some(p) => {
            let n = (p.dof as usize).min(msgs::MAX_DOF);
            let tau: Vec<String> = p.tau_max[..n]
                .iter()
                .map(|v| if v.is_finite() { format!("{v:.0}") } else { "inf".into() })
                .collect();
            format!(
                "plant: {} {} DOF at {:.0} Hz{}, wire v{}, tau_max [{}] N m",
                p.model_name(),
                p.dof,
                p.rate_hz,
                if p.lockstep != 0 { " lockstep" } else { "" },
                p.wire_version,
                tau.join(", ")
            )
        }
    }));
    out
}

fn events(m: &Model, rows: usize) -> Paragraph<'static> {
    let mut lines: Vec<Line> = Vec::new();
    let s = &m.safety;
    lines.push(Line::from(match s.last_entry {
        Some((t, r)) => format!(
            "safe-state entries seen: {} (last at t={t:.3} s: {})",
            s.entries,
            reason(r)
        ),
        None => format!("safe-state entries seen: {}", s.entries),
    }));
    if m.events.is_empty() {
        lines.push(Line::from("no events received"));
    }
    for e in m.events.iter().rev().take(rows.max(1)) {
        lines.push(Line::from(format!("t={:8.3} s  {}", e.t, describe(e))));
    }
    let title = format!("safety and events ({} received, {} lost)", m.events_seen, m.events_lost);
    Paragraph::new(lines).wrap(Wrap { trim: false }).block(boxed(title))
}

/// The frame as text, one line per row, trailing blanks trimmed (headless output and tests).
pub fn to_text(buf: &ratatui::buffer::Buffer) -> String {
    let area = buf.area;
    let mut out = String::new();
    for y in area.top()..area.bottom() {
        let mut line = String::new();
        for x in area.left()..area.right() {
            line.push_str(buf[(x, y)].symbol());
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}
