//! Minimal SVG line plots for reports: stacked panels sharing the time axis, "nice" ticks,
//! axis labels with units, legends, optional log scale, event marks drawn across every panel.
//! No dependency, deterministic output.

use std::fmt::Write as _;

pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
    /// Index into the palette (the same law keeps its colour across panels).
    pub color: usize,
}

pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub log_y: bool,
    pub series: Vec<Series>,
}

/// What an event mark on a time axis stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum MarkKind {
    /// The controller entered its safe state.
    SafeEntry,
    /// It left the safe state (the law runs again).
    SafeExit,
    /// The plant's true parameters changed (a payload picked up, a parameter change).
    ParameterChange,
    /// The plant saturated the torque (a span of ticks flagged saturated).
    Saturation,
}

impl MarkKind {
    /// The SVG class (`mark <class>`) and legend text.
    pub fn class(self) -> &'static str {
        match self {
            MarkKind::SafeEntry => "safe-entry",
            MarkKind::SafeExit => "safe-exit",
            MarkKind::ParameterChange => "parameter-change",
            MarkKind::Saturation => "saturation",
        }
    }
    fn legend(self) -> &'static str {
        match self {
            MarkKind::SafeEntry => "safe state entered",
            MarkKind::SafeExit => "safe state left",
            MarkKind::ParameterChange => "true parameters change",
            MarkKind::Saturation => "torque saturated",
        }
    }
    fn color(self) -> &'static str {
        match self {
            MarkKind::SafeEntry => "#d62728",
            MarkKind::SafeExit => "#2ca02c",
            MarkKind::ParameterChange => "#9467bd",
            MarkKind::Saturation => "#ff7f0e",
        }
    }
}

/// An event at `t0` (a vertical line) or over [t0, t1] (a shaded span), on every panel's time
/// axis; `label` (run and detail) is its tooltip.
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    pub t0: f64,
    pub t1: f64,
    pub kind: MarkKind,
    pub label: String,
}

pub const PALETTE: [&str; 10] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22",
];
const W: f64 = 900.0;
const PANEL_H: f64 = 260.0;
const LEFT: f64 = 80.0;
const RIGHT: f64 = 260.0;
const TOP: f64 = 64.0;
const GAP: f64 = 70.0;

/// One legend entry at (lx, ly): a short line in the series' colour (and dash), then its label.
pub fn legend_entry(s: &mut String, lx: f64, ly: f64, color: &str, dash: &str, label: &str) {
    let _ = writeln!(
        s,
        r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{color}" stroke-width="2"{dash}/>"#,
        lx + 24.0
    );
    let _ = writeln!(s, r#"<text x="{}" y="{}">{}</text>"#, lx + 30.0, ly + 4.0, esc(label));
}

pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Ticks at 1, 2 or 5 times a power of ten covering [lo, hi].
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| raw <= *s)
        .unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() * step;
    (0..)
        .map(|k| start + k as f64 * step)
        .take_while(|v| *v <= hi + step * 1e-9)
        .collect()
}

pub fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Keep at most ~2 points per pixel column: the min and max of each bucket, so peaks survive.
pub fn decimate(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    if points.len() <= 2 * buckets || buckets == 0 {
        return points.to_vec();
    }
    let per = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 1);
    for chunk in points.chunks(per) {
        let (mut lo, mut hi) = (chunk[0], chunk[0]);
        for p in chunk {
            if p.1 < lo.1 {
                lo = *p;
            }
            if p.1 > hi.1 {
                hi = *p;
            }
        }
        if lo.0 <= hi.0 {
            out.extend([lo, hi]);
        } else {
            out.extend([hi, lo]);
        }
    }
    out
}

pub fn figure(title: &str, x_label: &str, panels: &[Panel]) -> String {
    figure_marked(title, x_label, panels, &[])
}

/// A figure whose x axis is time, with `marks` drawn across every panel (those inside its
/// time range) and a legend of their kinds under each panel's series legend.
pub fn figure_marked(title: &str, x_label: &str, panels: &[Panel], marks: &[Mark]) -> String {
    let h = TOP + panels.len() as f64 * (PANEL_H + GAP) + 10.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{h}" viewBox="0 0 {W} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" text-anchor="middle" font-size="16">{}</text>"#,
        W / 2.0,
        esc(title)
    );
    let (x0, x1) = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let (x0, x1) = if x1 > x0 { (x0, x1) } else { (0.0, 1.0) };
    let pw = W - LEFT - RIGHT;
    for (k, panel) in panels.iter().enumerate() {
        let top = TOP + k as f64 * (PANEL_H + GAP);
        let tr = |y: f64| if panel.log_y { y.max(1e-300).log10() } else { y };
        let ys = panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .filter(|y| y.is_finite() && (!panel.log_y || *y > 0.0));
        let (mut y0, mut y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(tr(y)), b.max(tr(y)))
        });
        if y1.partial_cmp(&y0) != Some(std::cmp::Ordering::Greater) {
            (y0, y1) = if y0.is_finite() {
                (y0 - 1.0, y0 + 1.0)
            } else {
                (0.0, 1.0)
            };
        }
        if panel.log_y {
            (y0, y1) = (y0.floor(), y1.ceil());
        } else {
            let pad = 0.05 * (y1 - y0);
            (y0, y1) = (y0 - pad, y1 + pad);
        }
        let px = |x: f64| LEFT + (x - x0) / (x1 - x0) * pw;
        let py = |y: f64| top + PANEL_H - (tr(y) - y0) / (y1 - y0) * PANEL_H;
        let _ = writeln!(
            s,
            r#"<text x="{LEFT}" y="{}" font-size="13">{}</text>"#,
            top - 8.0,
            esc(&panel.title)
        );
        let _ = writeln!(
            s,
            r##"<rect x="{LEFT}" y="{top}" width="{pw}" height="{PANEL_H}" fill="none" stroke="#333"/>"##
        );
        // Grid and ticks.
        for xt in nice_ticks(x0, x1, 8) {
            let x = px(xt);
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{}" stroke="#ddd"/>"##,
                top + PANEL_H
            );
            let _ = writeln!(
                s,
                r#"<text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"#,
                top + PANEL_H + 16.0,
                fmt_tick(xt)
            );
        }
        let yticks: Vec<f64> = if panel.log_y {
            (y0 as i32..=y1 as i32).map(|e| e as f64).collect()
        } else {
            nice_ticks(y0, y1, 5)
        };
        for yt in yticks {
            let y = top + PANEL_H - (yt - y0) / (y1 - y0) * PANEL_H;
            let label = if panel.log_y {
                format!("1e{}", yt as i32)
            } else {
                fmt_tick(yt)
            };
            let _ = writeln!(
                s,
                r##"<line x1="{LEFT}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/>"##,
                LEFT + pw
            );
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{:.1}" text-anchor="end">{label}</text>"#,
                LEFT - 6.0,
                y + 4.0
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle" transform="rotate(-90 {} {})">{}</text>"#,
            LEFT - 55.0,
            top + PANEL_H / 2.0,
            LEFT - 55.0,
            top + PANEL_H / 2.0,
            esc(&panel.y_label)
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            LEFT + pw / 2.0,
            top + PANEL_H + 34.0,
            esc(x_label)
        );
        // Series, clipped to the panel.
        let _ = writeln!(
            s,
            r#"<clipPath id="c{k}"><rect x="{LEFT}" y="{top}" width="{pw}" height="{PANEL_H}"/></clipPath>"#
        );
        let shown: Vec<&Mark> = marks.iter().filter(|m| m.t1 >= x0 && m.t0 <= x1).collect();
        for m in &shown {
            let color = m.kind.color();
            let (a, b) = (px(m.t0.max(x0)), px(m.t1.min(x1)));
            let class = m.kind.class();
            let tip = esc(&m.label);
            if m.t1 > m.t0 {
                let _ = writeln!(
                    s,
                    r#"<rect class="mark {class}" x="{a:.1}" y="{top}" width="{:.1}" height="{PANEL_H}" fill="{color}" fill-opacity="0.18"><title>{tip}</title></rect>"#,
                    (b - a).max(1.0)
                );
            } else {
                let _ = writeln!(
                    s,
                    r#"<line class="mark {class}" x1="{a:.1}" y1="{top}" x2="{a:.1}" y2="{}" stroke="{color}" stroke-width="1.5" stroke-dasharray="3 3"><title>{tip}</title></line>"#,
                    top + PANEL_H
                );
            }
        }
        let mut kinds: Vec<MarkKind> = shown.iter().map(|m| m.kind).collect();
        kinds.sort();
        kinds.dedup();
        for (j, kind) in kinds.iter().enumerate() {
            let ly = top + 14.0 + (panel.series.len() + j) as f64 * 16.0 + 6.0;
            let lx = LEFT + pw + 12.0;
            let _ = writeln!(
                s,
                r#"<rect x="{lx}" y="{:.1}" width="24" height="8" fill="{}" fill-opacity="0.5"/>"#,
                ly - 4.0,
                kind.color()
            );
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{}">{}</text>"#,
                lx + 30.0,
                ly + 4.0,
                kind.legend()
            );
        }
        for (i, ser) in panel.series.iter().enumerate() {
            let color = PALETTE[ser.color % PALETTE.len()];
            let pts: String = decimate(&ser.points, pw as usize)
                .iter()
                .filter(|p| p.1.is_finite() && (!panel.log_y || p.1 > 0.0))
                .map(|p| format!("{:.1},{:.1} ", px(p.0), py(p.1)))
                .collect();
            let dash = if ser.dashed { r#" stroke-dasharray="6 4""# } else { "" };
            let _ = writeln!(
                s,
                r#"<polyline clip-path="url(#c{k})" fill="none" stroke="{color}" stroke-width="1.2"{dash} points="{pts}"/>"#
            );
            legend_entry(
                &mut s,
                LEFT + pw + 12.0,
                top + 14.0 + i as f64 * 16.0,
                color,
                dash,
                &ser.label,
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_cover_the_range() {
        assert_eq!(nice_ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = nice_ticks(-0.013, 0.042, 5);
        assert!(
            t.first().unwrap() >= &-0.013 && t.last().unwrap() <= &0.042 && t.len() >= 3,
            "{t:?}"
        );
    }

    #[test]
    fn decimation_keeps_extremes() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|k| (k as f64, if k == 5_003 { 9.0 } else { 0.0 }))
            .collect();
        let d = decimate(&pts, 100);
        assert!(d.len() <= 202);
        assert!(d.iter().any(|p| p.1 == 9.0));
    }

    #[test]
    fn marks_are_drawn_on_every_panel_inside_the_time_range_only() {
        let panel = |t: &str| Panel {
            title: t.into(),
            y_label: "y".into(),
            log_y: false,
            series: vec![Series {
                label: "a".into(),
                points: vec![(0.0, 0.0), (10.0, 1.0)],
                dashed: false,
                color: 0,
            }],
        };
        let mark = |t0: f64, t1: f64, kind| Mark {
            t0,
            t1,
            kind,
            label: "run a".into(),
        };
        let marks = [
            mark(5.0, 5.0, MarkKind::ParameterChange),
            mark(2.0, 3.0, MarkKind::Saturation),
            mark(20.0, 20.0, MarkKind::SafeEntry),
        ];
        let svg = figure_marked("t", "time [s]", &[panel("1"), panel("2")], &marks);
        assert_eq!(svg.matches(r#"<line class="mark parameter-change""#).count(), 2);
        assert_eq!(svg.matches(r#"<rect class="mark saturation""#).count(), 2);
        // Outside [0, 10] s: not drawn, not in the legend.
        assert!(!svg.contains("safe-entry") && !svg.contains("safe state entered"));
        assert_eq!(svg.matches("true parameters change").count(), 2);
        // The change at t = 5 s sits in the middle of the plot area.
        let mid = LEFT + (W - LEFT - RIGHT) / 2.0;
        assert!(svg.contains(&format!(r#"x1="{mid:.1}""#)), "{svg}");
    }

    #[test]
    fn figure_has_labels_legend_and_one_polyline_per_series() {
        let panel = Panel {
            title: "joint 1".into(),
            y_label: "|q~| [rad]".into(),
            log_y: true,
            series: vec![
                Series {
                    label: "a".into(),
                    points: vec![(0.0, 1e-3), (1.0, 1e-5)],
                    dashed: false,
                    color: 0,
                },
                Series {
                    label: "b<c".into(),
                    points: vec![(0.0, 1e-2), (1.0, 1e-4)],
                    dashed: true,
                    color: 1,
                },
            ],
        };
        let svg = figure("t", "time [s]", &[panel]);
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(
            svg.contains("time [s]") && svg.contains("|q~| [rad]") && svg.contains("b&lt;c") && svg.contains("1e-5")
        );
    }
}
