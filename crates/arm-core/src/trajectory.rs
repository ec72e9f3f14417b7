//! Desired trajectories q_d(t) with their first two derivatives.

use crate::model::VecN;

/// Desired position, velocity and acceleration at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Desired<const N: usize> {
    pub q: VecN<N>,
    pub qd: VecN<N>,
    pub qdd: VecN<N>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory<const N: usize> {
    /// Constant set point.
    Hold { q: VecN<N> },
    /// Per joint: q_d = offset + A sin(w t + phase).
    Sinusoid {
        amplitude: VecN<N>,
        omega: VecN<N>,
        phase: VecN<N>,
        offset: VecN<N>,
    },
    /// Source 002: q1d = 1.5 + cos 2t - cos 4t, q2d = 1.5 + sin t + sin 2t (2-DOF only).
    SadeghHorowitz,
    /// Per joint: q_d = offset + A (1 - cos w t), starting at rest (the Slotine-Li textbook
    /// trajectory 30 deg (1 - cos 2 pi t) / 45 deg (1 - cos 2 pi t)).
    RaisedCosine {
        amplitude: VecN<N>,
        omega: VecN<N>,
        offset: VecN<N>,
    },
    /// Per joint: q''_d a square wave of +-A with period T (+A in the first half). With
    /// q'_d(0) = -A T / 4 the velocity is a zero-mean triangle wave and q_d is periodic about
    /// `offset` (source 001's second experiment).
    SquareAccel {
        amplitude: VecN<N>,
        period: VecN<N>,
        offset: VecN<N>,
    },
    /// Minimum-jerk move from `from` to `to` over `duration` s starting at `start` s
    /// (q = from + (to - from)(10 u^3 - 15 u^4 + 6 u^5)), holding before and after.
    MinimumJerk {
        from: VecN<N>,
        to: VecN<N>,
        start: f64,
        duration: f64,
    },
    /// First motion of a real arm: hold the measured pose for `hold` s, then the minimum-jerk
    /// move to `to` over `duration` s, then hold `to`. The start (trajectory time t_0 and pose
    /// q_0 of the first valid state) is unknown until the arm reports it: the controller sets it
    /// with [`Trajectory::start_from`] before its first tick. Not started, q_d = `to` at rest.
    MoveTo {
        to: VecN<N>,
        hold: f64,
        duration: f64,
        start: Option<(f64, VecN<N>)>,
    },
    /// A circle of `radius` about `center` in the plane of coordinates `axes` (the others held
    /// at `center`): angle theta = phase + omega rho(t), starting at rest, its speed ramped up
    /// over `ramp` s by a minimum-jerk profile (see [`ramped_time`]).
    Circle {
        center: VecN<N>,
        radius: f64,
        omega: f64,
        phase: f64,
        axes: (usize, usize),
        ramp: f64,
    },
    /// A rectangle of `size` (along `axes`) about `center`, its corners blended by quarter
    /// circles of radius `blend` (velocity continuous, acceleration v^2 / blend in the arcs),
    /// traversed counter-clockwise at `speed` from the middle of its first side, the speed
    /// ramped up over `ramp` s as for the circle.
    Rectangle {
        center: VecN<N>,
        size: (f64, f64),
        blend: f64,
        speed: f64,
        axes: (usize, usize),
        ramp: f64,
    },
    /// Samples (t, q_d, q'_d, q''_d), linearly interpolated; held at the ends.
    Table {
        samples: std::sync::Arc<[(f64, Desired<N>)]>,
    },
}

impl<const N: usize> Trajectory<N> {
    /// DOF counts this trajectory is defined for (`None` = any).
    pub fn required_dof(&self) -> Option<usize> {
        match self {
            Trajectory::SadeghHorowitz => Some(2),
            _ => None,
        }
    }

    /// Whether this trajectory starts from the measured pose and has not been given it yet.
    pub fn needs_start(&self) -> bool {
        matches!(self, Trajectory::MoveTo { start: None, .. })
    }

    /// Anchor a [`Trajectory::MoveTo`] at the first valid state: pose `q` at trajectory time `t`.
    /// Later calls, and other kinds, change nothing (the start is taken once). Allocation-free.
    #[inline]
    pub fn start_from(&mut self, t: f64, q: &VecN<N>) {
        if let Trajectory::MoveTo {
            start: start @ None, ..
        } = self
        {
            *start = Some((t, *q));
        }
    }

    pub fn eval(&self, t: f64) -> Desired<N> {
        match self {
            Trajectory::Hold { q } => Desired {
                q: *q,
                qd: VecN::zeros(),
                qdd: VecN::zeros(),
            },
            Trajectory::Sinusoid {
                amplitude,
                omega,
                phase,
                offset,
            } => {
                let mut d = Desired {
                    q: *offset,
                    qd: VecN::zeros(),
                    qdd: VecN::zeros(),
                };
                for j in 0..N {
                    let (a, w) = (amplitude[j], omega[j]);
                    let (s, c) = (w * t + phase[j]).sin_cos();
                    d.q[j] += a * s;
                    d.qd[j] = a * w * c;
                    d.qdd[j] = -a * w * w * s;
                }
                d
            }
            Trajectory::RaisedCosine {
                amplitude,
                omega,
                offset,
            } => {
                let mut d = Desired {
                    q: *offset,
                    qd: VecN::zeros(),
                    qdd: VecN::zeros(),
                };
                for j in 0..N {
                    let (a, w) = (amplitude[j], omega[j]);
                    let (s, c) = (w * t).sin_cos();
                    d.q[j] += a * (1.0 - c);
                    d.qd[j] = a * w * s;
                    d.qdd[j] = a * w * w * c;
                }
                d
            }
            Trajectory::SquareAccel {
                amplitude,
                period,
                offset,
            } => {
                let mut d = Desired {
                    q: *offset,
                    qd: VecN::zeros(),
                    qdd: VecN::zeros(),
                };
                for j in 0..N {
                    let (a, p) = (amplitude[j], period[j]);
                    let tau = t.rem_euclid(p);
                    let h = p / 2.0;
                    if tau < h {
                        // v = -A T/4 + A tau, q = q0 - A T/4 tau + A tau^2 / 2
                        d.qdd[j] = a;
                        d.qd[j] = -a * p / 4.0 + a * tau;
                        d.q[j] += -a * p / 4.0 * tau + 0.5 * a * tau * tau;
                    } else {
                        let u = tau - h;
                        d.qdd[j] = -a;
                        d.qd[j] = a * p / 4.0 - a * u;
                        d.q[j] += a * p / 4.0 * u - 0.5 * a * u * u;
                    }
                }
                d
            }
            Trajectory::MinimumJerk {
                from,
                to,
                start,
                duration,
            } => minimum_jerk(from, to, *start, *duration, t),
            Trajectory::MoveTo {
                to,
                hold,
                duration,
                start,
            } => match start {
                Some((t0, from)) => minimum_jerk(from, to, t0 + hold, *duration, t),
                None => Desired {
                    q: *to,
                    qd: VecN::zeros(),
                    qdd: VecN::zeros(),
                },
            },
            Trajectory::Table { samples } => {
                let k = samples.partition_point(|(ts, _)| *ts <= t);
                if k == 0 {
                    let rest = Desired {
                        q: VecN::zeros(),
                        qd: VecN::zeros(),
                        qdd: VecN::zeros(),
                    };
                    return samples.first().map_or(rest, |s| s.1);
                }
                if k >= samples.len() {
                    return samples[samples.len() - 1].1;
                }
                let ((t0, a), (t1, b)) = (&samples[k - 1], &samples[k]);
                let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
                Desired {
                    q: a.q + (b.q - a.q) * w,
                    qd: a.qd + (b.qd - a.qd) * w,
                    qdd: a.qdd + (b.qdd - a.qdd) * w,
                }
            }
            Trajectory::Circle {
                center,
                radius,
                omega,
                phase,
                axes,
                ramp,
            } => {
                let (rho, rho_d, rho_dd) = ramped_time(t, *ramp);
                let th = phase + omega * rho;
                let (thd, thdd) = (omega * rho_d, omega * rho_dd);
                let (s, c) = th.sin_cos();
                let mut d = Desired {
                    q: *center,
                    qd: VecN::zeros(),
                    qdd: VecN::zeros(),
                };
                let (a, b) = *axes;
                d.q[a] += radius * c;
                d.q[b] += radius * s;
                d.qd[a] = -radius * s * thd;
                d.qd[b] = radius * c * thd;
                d.qdd[a] = -radius * (c * thd * thd + s * thdd);
                d.qdd[b] = radius * (-s * thd * thd + c * thdd);
                d
            }
            Trajectory::Rectangle {
                center,
                size,
                blend,
                speed,
                axes,
                ramp,
            } => {
                let (rho, rho_d, rho_dd) = ramped_time(t, *ramp);
                let (p, tangent, curvature) = rounded_rectangle(size.0, size.1, *blend, speed * rho);
                let (sd, sdd) = (speed * rho_d, speed * rho_dd);
                // p'' = T s'' + kappa n s'^2, n the inward normal (T turned +90 degrees).
                let normal = (-tangent.1, tangent.0);
                let mut d = Desired {
                    q: *center,
                    qd: VecN::zeros(),
                    qdd: VecN::zeros(),
                };
                let (a, b) = *axes;
                d.q[a] += p.0;
                d.q[b] += p.1;
                d.qd[a] = tangent.0 * sd;
                d.qd[b] = tangent.1 * sd;
                d.qdd[a] = tangent.0 * sdd + curvature * normal.0 * sd * sd;
                d.qdd[b] = tangent.1 * sdd + curvature * normal.1 * sd * sd;
                d
            }
            Trajectory::SadeghHorowitz => {
                let mut d = Desired {
                    q: VecN::zeros(),
                    qd: VecN::zeros(),
                    qdd: VecN::zeros(),
                };
                if N >= 2 {
                    d.q[0] = 1.5 + (2.0 * t).cos() - (4.0 * t).cos();
                    d.qd[0] = -2.0 * (2.0 * t).sin() + 4.0 * (4.0 * t).sin();
                    d.qdd[0] = -4.0 * (2.0 * t).cos() + 16.0 * (4.0 * t).cos();
                    d.q[1] = 1.5 + t.sin() + (2.0 * t).sin();
                    d.qd[1] = t.cos() + 2.0 * (2.0 * t).cos();
                    d.qdd[1] = -t.sin() - 4.0 * (2.0 * t).sin();
                }
                d
            }
        }
    }
}

/// Minimum-jerk move from `from` to `to` over `duration` s from `start` s, at rest before and
/// after: q = from + (to - from) s(u), s(u) = 10 u^3 - 15 u^4 + 6 u^5, u = (t - start) / duration
/// (zero velocity and acceleration at both ends).
#[inline]
fn minimum_jerk<const N: usize>(from: &VecN<N>, to: &VecN<N>, start: f64, duration: f64, t: f64) -> Desired<N> {
    let u = ((t - start) / duration).clamp(0.0, 1.0);
    let moving = t > start && t < start + duration;
    let (u2, u3) = (u * u, u * u * u);
    let s = 10.0 * u3 - 15.0 * u3 * u + 6.0 * u3 * u2;
    let (ds, dds) = if moving {
        let ds = (30.0 * u2 - 60.0 * u3 + 30.0 * u3 * u) / duration;
        (ds, (60.0 * u - 180.0 * u2 + 120.0 * u3) / (duration * duration))
    } else {
        (0.0, 0.0)
    };
    let delta = to - from;
    Desired {
        q: from + delta * s,
        qd: delta * ds,
        qdd: delta * dds,
    }
}

/// Path time with a smooth start: rho(t) with rho' = s(t / T) rising from 0 to 1 over the ramp
/// T by the minimum-jerk profile s(u) = 10 u^3 - 15 u^4 + 6 u^5, then rho' = 1. Integrated:
/// rho = T (5/2 u^4 - 3 u^5 + u^6) during the ramp, t - T/2 after it. Returns (rho, rho', rho'').
/// Zero `ramp`: rho = t.
#[inline]
pub fn ramped_time(t: f64, ramp: f64) -> (f64, f64, f64) {
    if t <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if ramp <= 0.0 {
        return (t, 1.0, 0.0);
    }
    if t >= ramp {
        return (t - 0.5 * ramp, 1.0, 0.0);
    }
    let u = t / ramp;
    let (u2, u3) = (u * u, u * u * u);
    let rho = ramp * (2.5 * u2 * u2 - 3.0 * u3 * u2 + u3 * u3);
    let rho_d = 10.0 * u3 - 15.0 * u3 * u + 6.0 * u3 * u2;
    let rho_dd = (30.0 * u2 - 60.0 * u3 + 30.0 * u3 * u) / ramp;
    (rho, rho_d, rho_dd)
}

/// The point at arc length `s` (wrapped) along a w x h rectangle centred on the origin, corners
/// rounded with radius r (0 <= r <= min(w, h)/2), counter-clockwise from the middle of the
/// bottom side: (point, unit tangent, curvature: 1/r in the arcs, 0 on the sides).
#[inline]
pub fn rounded_rectangle(w: f64, h: f64, r: f64, s: f64) -> ((f64, f64), (f64, f64), f64) {
    let (a, b) = (0.5 * w - r, 0.5 * h - r); // half lengths of the straight parts
    let arc = 0.5 * std::f64::consts::PI * r;
    let perimeter = 4.0 * (a + b) + 4.0 * arc;
    if perimeter <= 0.0 {
        return ((0.0, 0.0), (1.0, 0.0), 0.0);
    }
    let mut s = s.rem_euclid(perimeter);
    // Side k (k = 0 bottom, 1 right, 2 top, 3 left), each followed by its corner arc; the
    // pieces of side 0 are split at its middle (the start).
    let sides = [(a, (0.0, -0.5 * h), (1.0, 0.0)), (b, (0.5 * w, 0.0), (0.0, 1.0))];
    let piece = |k: usize| -> (f64, (f64, f64), (f64, f64)) {
        // The half length, centre point and direction of side k (k mod 4), by symmetry.
        let (half, c, d) = sides[k % 2];
        if k >= 2 {
            (half, (-c.0, -c.1), (-d.0, -d.1))
        } else {
            (half, c, d)
        }
    };
    // First half of side 0.
    for k in 0..4 {
        let (half, c, d) = piece(k);
        let run = if k == 0 { half } else { 2.0 * half };
        let from = if k == 0 { 0.0 } else { -half };
        if s <= run {
            let x = from + s;
            return ((c.0 + d.0 * x, c.1 + d.1 * x), d, 0.0);
        }
        s -= run;
        // The corner after side k: centre inside the corner, from direction d turning left.
        if s <= arc {
            let end = (c.0 + d.0 * half, c.1 + d.1 * half);
            let inward = (-d.1, d.0);
            let centre = (end.0 + inward.0 * r, end.1 + inward.1 * r);
            let phi = s / r.max(f64::MIN_POSITIVE);
            // Radius vector from the centre starts at -inward and turns by phi.
            let (sp, cp) = phi.sin_cos();
            let rv = (-inward.0 * cp + d.0 * sp, -inward.1 * cp + d.1 * sp);
            let tangent = (d.0 * cp + inward.0 * sp, d.1 * cp + inward.1 * sp);
            return ((centre.0 + r * rv.0, centre.1 + r * rv.1), tangent, 1.0 / r);
        }
        s -= arc;
    }
    // The second half of side 0, back to the start.
    let (_, c, d) = piece(0);
    let x = -a + s;
    ((c.0 + d.0 * x, c.1 + d.1 * x), d, 0.0)
}

/// Peak speed of a minimum-jerk move of `distance` over `duration` s: s'(1/2) = 15/8, so
/// max |q'| = 15/8 |q_to - q_from| / T (reached at mid-move).
pub fn minimum_jerk_peak_speed(distance: f64, duration: f64) -> f64 {
    15.0 / 8.0 * distance.abs() / duration
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Derivatives agree with central differences of q_d.
    fn check_derivatives<const N: usize>(tr: &Trajectory<N>) {
        let h = 1e-5;
        for k in 0..50 {
            let t = 0.137 * k as f64;
            let (m, p, c) = (tr.eval(t - h), tr.eval(t + h), tr.eval(t));
            assert!(((p.q - m.q) / (2.0 * h) - c.qd).amax() < 1e-6, "qd at t={t}");
            assert!(((p.qd - m.qd) / (2.0 * h) - c.qdd).amax() < 1e-5, "qdd at t={t}");
        }
    }

    #[test]
    fn a_circle_starts_at_rest_on_its_circle_and_matches_its_derivatives() {
        let tr = Trajectory::<3>::Circle {
            center: VecN::<3>::new(0.1, 0.2, 0.3),
            radius: 0.05,
            omega: 2.0,
            phase: 0.4,
            axes: (0, 2),
            ramp: 0.8,
        };
        check_derivatives(&tr);
        let d0 = tr.eval(0.0);
        assert_eq!(d0.qd, VecN::<3>::zeros());
        for k in 0..100 {
            let d = tr.eval(0.05 * k as f64);
            let r = ((d.q[0] - 0.1).powi(2) + (d.q[2] - 0.3).powi(2)).sqrt();
            assert!((r - 0.05).abs() < 1e-15 && d.q[1] == 0.2, "off the circle at {k}");
        }
        // After the ramp: the full speed r omega.
        let v = tr.eval(2.0).qd.norm();
        assert!((v - 0.1).abs() < 1e-12, "speed {v}");
    }

    #[test]
    fn a_rounded_rectangle_is_a_closed_smooth_path_at_constant_speed() {
        let (w, h, r) = (0.2, 0.1, 0.02);
        let tr = Trajectory::<2>::Rectangle {
            center: VecN::<2>::new(1.0, -1.0),
            size: (w, h),
            blend: r,
            speed: 0.1,
            axes: (0, 1),
            ramp: 0.5,
        };
        // Velocity everywhere the derivative of the position (acceleration jumps where a side
        // meets an arc: checked only through the velocity).
        let dt = 1e-5;
        for k in 0..400 {
            let t = 0.0123 * k as f64;
            let (m, p, c) = (tr.eval(t - dt), tr.eval(t + dt), tr.eval(t));
            assert!(((p.q - m.q) / (2.0 * dt) - c.qd).amax() < 1e-6, "qd at t={t}");
            assert!((c.q[0] - 1.0).abs() <= w / 2.0 + 1e-12 && (c.q[1] + 1.0).abs() <= h / 2.0 + 1e-12);
            if t > 0.5 {
                assert!((c.qd.norm() - 0.1).abs() < 1e-9, "speed {} at {t}", c.qd.norm());
                let a = c.qdd.norm();
                assert!(a < 0.1 * 0.1 / r + 1e-9, "acceleration {a} above v^2/r");
            }
        }
        // Closed: one perimeter later (at full speed) the same point.
        let perimeter = 2.0 * (w - 2.0 * r) + 2.0 * (h - 2.0 * r) + std::f64::consts::TAU * r;
        let (a, b) = (tr.eval(1.0), tr.eval(1.0 + perimeter / 0.1));
        assert!((a.q - b.q).amax() < 1e-12 && (a.qd - b.qd).amax() < 1e-9);
        // Starts at rest at the middle of the first side.
        let d = tr.eval(0.0);
        assert!((d.q - VecN::<2>::new(1.0, -1.0 - h / 2.0)).amax() < 1e-15 && d.qd == VecN::<2>::zeros());
        // Sharp corners (r = 0) stay on the rectangle too.
        let ((x, y), _, _) = rounded_rectangle(w, h, 0.0, 0.1 + 0.05);
        assert!((x - 0.1).abs() < 1e-12 && (y - 0.0).abs() < 1e-12, "({x}, {y})");
    }

    #[test]
    fn sinusoid_derivatives_and_values() {
        let tr = Trajectory::<2>::Sinusoid {
            amplitude: VecN::<2>::new(1.0, 1.0),
            omega: VecN::<2>::new(1.0, 1.0),
            phase: VecN::<2>::new(0.0, std::f64::consts::FRAC_PI_2),
            offset: VecN::<2>::zeros(),
        };
        check_derivatives(&tr);
        // (sin t, cos t)
        let d = tr.eval(0.7);
        assert!((d.q[0] - 0.7f64.sin()).abs() < 1e-15 && (d.q[1] - 0.7f64.cos()).abs() < 1e-15);
    }

    #[test]
    fn sadegh_horowitz_derivatives_and_start() {
        let tr = Trajectory::<2>::SadeghHorowitz;
        check_derivatives(&tr);
        let d = tr.eval(0.0);
        assert_eq!(d.q, VecN::<2>::new(1.5, 1.5));
    }

    #[test]
    fn raised_cosine_starts_at_rest_and_matches_its_derivatives() {
        let tr = Trajectory::<2>::RaisedCosine {
            amplitude: VecN::<2>::new(30f64.to_radians(), 45f64.to_radians()),
            omega: VecN::<2>::repeat(std::f64::consts::TAU),
            offset: VecN::zeros(),
        };
        check_derivatives(&tr);
        let d = tr.eval(0.0);
        assert_eq!((d.q, d.qd), (VecN::zeros(), VecN::zeros()));
        assert!((tr.eval(0.5).q[0] - 60f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn square_acceleration_integrates_to_a_periodic_motion() {
        let tr = Trajectory::<1>::SquareAccel {
            amplitude: VecN::<1>::new(2.0),
            period: VecN::<1>::new(2.0),
            offset: VecN::<1>::new(0.3),
        };
        // Away from the switching instants the derivatives are consistent.
        let h = 1e-6;
        for t in [0.2, 0.7, 1.3, 1.8, 2.6, 3.4] {
            let (m, p, c) = (tr.eval(t - h), tr.eval(t + h), tr.eval(t));
            assert!(((p.q - m.q) / (2.0 * h) - c.qd).amax() < 1e-6, "qd at {t}");
            assert!(((p.qd - m.qd) / (2.0 * h) - c.qdd).amax() < 1e-6, "qdd at {t}");
            assert_eq!(c.qdd[0].abs(), 2.0);
        }
        // q and q' are continuous at the switches and periodic.
        for t in [1.0, 2.0, 3.0] {
            let (a, b) = (tr.eval(t - 1e-9), tr.eval(t + 1e-9));
            assert!((a.q - b.q).amax() < 1e-8 && (a.qd - b.qd).amax() < 1e-8, "jump at {t}");
        }
        assert!((tr.eval(0.0).q - tr.eval(4.0).q).amax() < 1e-12);
        assert!((tr.eval(0.25).qd - tr.eval(4.25).qd).amax() < 1e-12);
    }

    #[test]
    fn minimum_jerk_moves_between_rest_states() {
        let tr = Trajectory::<2>::MinimumJerk {
            from: VecN::<2>::new(0.0, 1.0),
            to: VecN::<2>::new(1.0, -1.0),
            start: 1.0,
            duration: 2.0,
        };
        check_derivatives(&tr);
        let (a, m, b) = (tr.eval(0.5), tr.eval(2.0), tr.eval(3.5));
        assert_eq!((a.q, a.qd), (VecN::<2>::new(0.0, 1.0), VecN::zeros()));
        assert!((m.q - VecN::<2>::new(0.5, 0.0)).amax() < 1e-12, "midpoint {:?}", m.q);
        assert_eq!(
            (b.q, b.qd, b.qdd),
            (VecN::<2>::new(1.0, -1.0), VecN::zeros(), VecN::zeros())
        );
    }

    #[test]
    fn table_interpolates_and_holds_at_the_ends() {
        let d = |q: f64| Desired {
            q: VecN::<1>::new(q),
            qd: VecN::<1>::new(2.0 * q),
            qdd: VecN::<1>::new(0.0),
        };
        let tr = Trajectory::<1>::Table {
            samples: vec![(0.0, d(0.0)), (1.0, d(1.0)), (3.0, d(0.0))].into(),
        };
        assert_eq!(tr.eval(-1.0).q[0], 0.0);
        assert!((tr.eval(0.25).q[0] - 0.25).abs() < 1e-15);
        assert!((tr.eval(2.0).q[0] - 0.5).abs() < 1e-15 && (tr.eval(2.0).qd[0] - 1.0).abs() < 1e-15);
        assert_eq!(tr.eval(10.0).q[0], 0.0);
    }

    /// A first motion as the controller makes it: the start is the first valid state's time and pose.
    fn move_to(t0: f64, from: [f64; 3]) -> (Trajectory<3>, VecN<3>, VecN<3>) {
        let to = VecN::<3>::new(0.0, -0.785, 1.571);
        let mut tr = Trajectory::<3>::MoveTo {
            to,
            hold: 2.0,
            duration: 8.0,
            start: None,
        };
        let from = VecN::<3>::from(from);
        assert!(tr.needs_start());
        tr.start_from(t0, &from);
        assert!(!tr.needs_start());
        (tr, from, to)
    }

    #[test]
    fn move_to_holds_until_it_is_given_the_measured_pose_and_takes_it_once() {
        let to = VecN::<2>::new(0.3, -0.4);
        let mut tr = Trajectory::<2>::MoveTo {
            to,
            hold: 1.0,
            duration: 2.0,
            start: None,
        };
        // Not started: at rest at the target (the controller never ticks the law before the start).
        let d = tr.eval(5.0);
        assert_eq!((d.q, d.qd, d.qdd), (to, VecN::zeros(), VecN::zeros()));
        let first = VecN::<2>::new(1.0, 2.0);
        tr.start_from(0.5, &first);
        // A later state does not move the start.
        tr.start_from(0.7, &VecN::<2>::new(-1.0, -2.0));
        assert_eq!(tr.eval(0.5).q, first);
        assert_eq!(tr.eval(1.4).q, first);
        // Other kinds have no start to take.
        let mut hold = Trajectory::<2>::Hold { q: to };
        assert!(!hold.needs_start());
        hold.start_from(0.0, &first);
        assert_eq!(hold, Trajectory::<2>::Hold { q: to });
    }

    #[test]
    fn move_to_starts_at_the_measured_pose_at_rest_and_ends_at_the_target() {
        let t0 = 3.25;
        let (tr, from, to) = move_to(t0, [0.4, 0.2, -0.3]);
        // The hold: exactly the measured pose, no velocity, no acceleration (no jerk at the start).
        for t in [t0, t0 + 0.5, t0 + 1.999] {
            let d = tr.eval(t);
            assert_eq!((d.q, d.qd, d.qdd), (from, VecN::zeros(), VecN::zeros()), "t = {t}");
        }
        // Half-way through the move, half-way there (s(1/2) = 1/2).
        let mid = tr.eval(t0 + 2.0 + 4.0);
        assert!((mid.q - (from + to) / 2.0).amax() < 1e-15, "{:?}", mid.q);
        // At and after the end: the target, at rest.
        for t in [t0 + 10.0, t0 + 10.5, t0 + 100.0] {
            let d = tr.eval(t);
            assert!((d.q - to).amax() < 1e-15, "t = {t}: {:?}", d.q);
            assert_eq!((d.qd, d.qdd), (VecN::zeros(), VecN::zeros()), "t = {t}");
        }
        check_derivatives(&tr);
    }

    #[test]
    fn move_to_is_twice_continuously_differentiable_at_the_hold_and_the_end() {
        let t0 = 0.013;
        let (tr, _, to) = move_to(t0, [0.4, 0.2, -0.3]);
        let delta = (to - VecN::<3>::new(0.4, 0.2, -0.3)).amax();
        let (dur, h) = (8.0, 1e-7);
        for edge in [t0 + 2.0, t0 + 10.0] {
            let (a, b) = (tr.eval(edge - h), tr.eval(edge + h));
            // Near u = 0 or 1: q changes by O(u^3), q' by O(u^2), q'' by O(u) (60 delta u / T^2).
            let u = h / dur;
            assert!((a.q - b.q).amax() < 20.0 * delta * u * u * u, "q jumps at {edge}");
            assert!((a.qd - b.qd).amax() < 60.0 * delta * u * u / dur, "q' jumps at {edge}");
            assert!(
                (a.qdd - b.qdd).amax() < 120.0 * delta * u / (dur * dur),
                "q'' jumps at {edge}"
            );
        }
    }

    #[test]
    fn move_to_peak_speed_is_fifteen_eighths_of_the_mean_speed_at_mid_move() {
        let t0 = 0.0;
        let (tr, from, to) = move_to(t0, [0.4, 0.2, -0.3]);
        for j in 0..3 {
            let (mut peak, mut at) = (0.0f64, 0.0);
            for k in 0..=100_000 {
                let t = t0 + 2.0 + 8.0 * k as f64 / 100_000.0;
                let v = tr.eval(t).qd[j].abs();
                if v > peak {
                    (peak, at) = (v, t);
                }
            }
            let formula = minimum_jerk_peak_speed(to[j] - from[j], 8.0);
            assert!(
                (peak - formula).abs() < 1e-9 * formula,
                "joint {j}: {peak} vs {formula}"
            );
            assert!((at - (t0 + 6.0)).abs() < 1e-3, "joint {j}: peak at {at}");
        }
        assert_eq!(minimum_jerk_peak_speed(-2.0, 3.0), 1.25);
    }

    #[test]
    fn hold_is_at_rest() {
        let tr = Trajectory::<1>::Hold { q: VecN::<1>::new(0.4) };
        let d = tr.eval(3.0);
        assert_eq!((d.q[0], d.qd[0], d.qdd[0]), (0.4, 0.0, 0.0));
    }
}
