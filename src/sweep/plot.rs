//! A sweep's figures: a metric against a varied key's value, one line per series with a marker
//! at each grid value and an error bar from the min to the max over the runs it stands for (the
//! seeds, or the marginalised keys), the line through the mean. Log x for a geometric range;
//! log y where the values span more than a decade and a half. SVG, deterministic.

use crate::compare::svg::{esc, fmt_tick, legend_entry, nice_ticks, PALETTE};
use std::fmt::Write as _;

/// One point of a series: x, and the mean, min and max of y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dot {
    pub x: f64,
    pub mean: f64,
    pub min: f64,
    pub max: f64,
}

pub struct Series {
    pub label: String,
    pub dots: Vec<Dot>,
}

pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

const W: f64 = 900.0;
const PANEL_H: f64 = 240.0;
const LEFT: f64 = 80.0;
const RIGHT: f64 = 260.0;
const TOP: f64 = 64.0;
const GAP: f64 = 74.0;

/// An axis: its range in plot units (log10 of the value on a log axis) and its ticks.
struct Axis {
    log: bool,
    lo: f64,
    hi: f64,
}

impl Axis {
    /// Over the finite (and, on a log axis, positive) values, padded 5 %.
    fn over(values: impl Iterator<Item = f64>, log: bool) -> Self {
        let tr = |v: f64| if log { v.log10() } else { v };
        let (mut lo, mut hi) = values
            .filter(|v| v.is_finite() && (!log || *v > 0.0))
            .map(tr)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        } else if hi <= lo {
            let d = if log { 0.3 } else { lo.abs().max(1.0) * 0.1 };
            (lo, hi) = (lo - d, hi + d);
        }
        let pad = 0.05 * (hi - lo);
        Self {
            log,
            lo: lo - pad,
            hi: hi + pad,
        }
    }
    /// Position in [0, 1] of a value.
    fn frac(&self, v: f64) -> f64 {
        let t = if self.log { v.max(1e-300).log10() } else { v };
        (t - self.lo) / (self.hi - self.lo)
    }
    /// Tick values (not plot units).
    fn ticks(&self, target: usize) -> Vec<f64> {
        if !self.log {
            return nice_ticks(self.lo, self.hi, target);
        }
        let (a, b) = (self.lo.floor() as i32, self.hi.ceil() as i32);
        let inside = |v: &f64| {
            let l = v.log10();
            l >= self.lo - 1e-9 && l <= self.hi + 1e-9
        };
        let dense: Vec<f64> = (a..=b)
            .flat_map(|e| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(e)))
            .filter(inside)
            .collect();
        if dense.len() <= target + 2 && dense.len() >= 2 {
            return dense;
        }
        let decades: Vec<f64> = (a..=b).map(|e| 10f64.powi(e)).filter(inside).collect();
        if decades.len() >= 2 {
            decades
        } else {
            dense
        }
    }
}

/// Whether a panel's values call for a log y axis: all positive and over 1.5 decades.
fn wants_log(panel: &Panel) -> bool {
    let ys: Vec<f64> = panel
        .series
        .iter()
        .flat_map(|s| s.dots.iter().flat_map(|d| [d.min, d.max]))
        .filter(|y| y.is_finite())
        .collect();
    let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    !ys.is_empty() && lo > 0.0 && hi / lo > 10f64.powf(1.5)
}

pub fn figure(title: &str, x_label: &str, log_x: bool, panels: &[Panel]) -> String {
    let h = TOP + panels.len() as f64 * (PANEL_H + GAP) + 10.0;
    let pw = W - LEFT - RIGHT;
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
    let xs = Axis::over(
        panels
            .iter()
            .flat_map(|p| p.series.iter().flat_map(|s| s.dots.iter().map(|d| d.x))),
        log_x,
    );
    let px = |x: f64| LEFT + xs.frac(x) * pw;
    for (k, panel) in panels.iter().enumerate() {
        let top = TOP + k as f64 * (PANEL_H + GAP);
        let ys = Axis::over(
            panel
                .series
                .iter()
                .flat_map(|s| s.dots.iter().flat_map(|d| [d.min, d.max, d.mean])),
            wants_log(panel),
        );
        let py = |y: f64| top + PANEL_H - ys.frac(y) * PANEL_H;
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
        for xt in xs.ticks(8) {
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
        for yt in ys.ticks(5) {
            let y = py(yt);
            let _ = writeln!(
                s,
                r##"<line x1="{LEFT}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/>"##,
                LEFT + pw
            );
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{:.1}" text-anchor="end">{}</text>"#,
                LEFT - 6.0,
                y + 4.0,
                fmt_tick(yt)
            );
        }
        let (yl, ym) = (LEFT - 58.0, top + PANEL_H / 2.0);
        let _ = writeln!(
            s,
            r#"<text x="{yl}" y="{ym}" text-anchor="middle" transform="rotate(-90 {yl} {ym})">{}</text>"#,
            esc(&panel.y_label)
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            LEFT + pw / 2.0,
            top + PANEL_H + 34.0,
            esc(x_label)
        );
        let _ = writeln!(
            s,
            r#"<clipPath id="c{k}"><rect x="{LEFT}" y="{top}" width="{pw}" height="{PANEL_H}"/></clipPath>"#
        );
        for (i, ser) in panel.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let shown = |y: f64| y.is_finite() && (!ys.log || y > 0.0);
            let mut dots: Vec<&Dot> = ser.dots.iter().filter(|d| d.x.is_finite() && shown(d.mean)).collect();
            dots.sort_by(|a, b| a.x.total_cmp(&b.x));
            let pts: String = dots
                .iter()
                .map(|d| format!("{:.1},{:.1} ", px(d.x), py(d.mean)))
                .collect();
            let _ = writeln!(
                s,
                r#"<g class="series" clip-path="url(#c{k})"><polyline fill="none" stroke="{color}" stroke-width="1.4" points="{pts}"/>"#
            );
            for d in &dots {
                let (x, y) = (px(d.x), py(d.mean));
                if shown(d.min) && shown(d.max) && d.max > d.min {
                    let (a, b) = (py(d.min), py(d.max));
                    let _ = writeln!(
                        s,
                        r#"<path class="spread" d="M{x:.1},{a:.1}V{b:.1}M{:.1},{a:.1}h8M{:.1},{b:.1}h8" stroke="{color}" fill="none"/>"#,
                        x - 4.0,
                        x - 4.0
                    );
                }
                let _ = writeln!(s, r#"<circle cx="{x:.1}" cy="{y:.1}" r="3" fill="{color}"/>"#);
            }
            let _ = writeln!(s, "</g>");
            legend_entry(
                &mut s,
                LEFT + pw + 12.0,
                top + 14.0 + i as f64 * 16.0,
                color,
                "",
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

    fn panel(dots: Vec<Dot>) -> Panel {
        Panel {
            title: "p".into(),
            y_label: "y".into(),
            series: vec![Series {
                label: "kd".into(),
                dots,
            }],
        }
    }

    #[test]
    fn a_log_axis_puts_a_geometric_range_at_equal_steps() {
        let a = Axis::over([1.0, 10.0, 100.0].into_iter(), true);
        let f: Vec<f64> = [1.0, 10.0, 100.0].iter().map(|x| a.frac(*x)).collect();
        assert!(((f[1] - f[0]) - (f[2] - f[1])).abs() < 1e-12, "{f:?}");
        assert!(a.ticks(8).contains(&10.0));
        let lin = Axis::over([1.0, 10.0, 100.0].into_iter(), false);
        assert!(lin.frac(10.0) - lin.frac(1.0) < lin.frac(100.0) - lin.frac(10.0));
    }

    #[test]
    fn spread_is_drawn_only_where_there_is_one_and_y_goes_log_over_decades() {
        let d = |x: f64, mean: f64, min: f64, max: f64| Dot { x, mean, min, max };
        let p = panel(vec![d(1.0, 1e-4, 1e-4, 1e-4), d(2.0, 1e-2, 5e-3, 2e-2)]);
        assert!(wants_log(&p));
        let svg = figure("t", "kd", false, &[p]);
        assert_eq!(svg.matches("class=\"spread\"").count(), 1);
        assert_eq!(svg.matches("<circle").count(), 2);
        assert!(!wants_log(&panel(vec![
            d(1.0, 10.0, 10.0, 10.0),
            d(2.0, 20.0, 20.0, 20.0)
        ])));
        assert!(!wants_log(&panel(vec![
            d(1.0, 0.0, 0.0, 0.0),
            d(2.0, 20.0, 20.0, 20.0)
        ])));
    }
}
