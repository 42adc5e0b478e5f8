//! Where the filter starts: a robust fit of distance and velocity to the recent captures'
//! range candidates (acquisition).
//!
//! The fit is a Hough transform over velocity followed by least squares on the inliers. For
//! each trial velocity `v` on a grid over `[-v_max, v_max]` every candidate `(t_i, z_i, c_i)`
//! of the window is carried to the present, `a_i = z_i - v (t_i - t_now)`, and the
//! confidence-weighted histogram of the `a_i` (bins of `tol_m`) is searched for its heaviest
//! pair of neighbouring bins. The best `(v, a)` seeds a weighted least-squares line through the
//! nearest candidate of each capture within `2 tol_m` (twice, the second time around the first
//! fit). Every candidate of a capture takes part, not only its strongest: a target that is not
//! the strongest echo in every capture still gathers its captures. The grid step keeps the
//! line's error from the quantised velocity under `tol_m / 2` across the window.
//!
//! A line gives the window's mean velocity. A target that accelerates in the window (a robot
//! braking to a stop) moves at another velocity at its end, where the filter starts: by
//! `a T / 2` (0.75 m/s braking at 3 m/s^2 over 0.5 s), more than one phase-alias interval
//! `lambda / (2 dt)` of a channel at 30 captures/s (0.69 m/s on channel 5). So a parabola
//! `d = a + v x + c x^2` (`x = t - t_now`) is fitted to the line's inliers too, and when its
//! acceleration `2 c` lies [`ACCEL_SIGMAS`] standard errors from zero, the end fit
//! ([`Acquisition::fit_with_end`]) is the parabola's distance and velocity at `t_now` (`a`,
//! `v`) with their standard errors; otherwise the line's (whose errors are smaller when
//! nothing accelerates). The ranger starts from it where the line's error threatens a phase
//! alias (`Ranger::start_fit`). A takeover of a running track keeps the line
//! ([`Acquisition::fit`]): two echoes 0.3 m apart (a reflector in front of the target) that
//! share a line's inliers make a parabola of the switching between them (traced at 250
//! captures/s: -2.3 m/s^2 at 4 standard errors, which made the velocity check take the track
//! onto the reflector).

use std::collections::VecDeque;

/// Acquisition settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcquisitionParams {
    /// Length of the window the fit uses, s.
    pub window_s: f64,
    /// Largest speed the fit considers, m/s.
    pub max_speed_mps: f64,
    /// Inlier tolerance (histogram bin), m.
    pub tol_m: f64,
    /// Least fraction of the window's captures that must have an inlier.
    pub min_support: f64,
}

/// One capture's range candidate as the acquisition keeps it.
#[derive(Debug, Clone, Copy)]
struct Point {
    t_s: f64,
    z_m: f64,
    weight: f64,
    snr_db: f64,
    capture: u32,
}

/// A line `d(t) = d_m + v_mps (t - t_now)` fitted to the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    pub d_m: f64,
    pub v_mps: f64,
    /// Standard errors of the line at `t_now`, m and m/s.
    pub d_std_m: f64,
    pub v_std_mps: f64,
    /// Fraction of the window's captures with an inlier.
    pub support: f64,
    /// Mean SNR of the inliers, dB.
    pub snr_db: f64,
}

/// A parabola fitted to the window, at `t_now`.
#[derive(Debug, Clone, Copy)]
struct Parabola {
    d_m: f64,
    v_mps: f64,
    d_std_m: f64,
    v_std_mps: f64,
    accel_mps2: f64,
    accel_std_mps2: f64,
}

/// A fitted line slower than this is static, m/s.
pub const STATIC_MPS: f64 = 0.1;
/// Most points the window keeps (16 candidates x 512 captures: > 4 s at 125 captures/s).
const MAX_POINTS: usize = 8192;
/// Histogram bins (covers 0.05 m bins up to ~100 m; farther distances are clipped).
const MAX_BINS: usize = 2048;
/// A parabola's acceleration this many standard errors from zero makes the end fit the
/// parabola's distance and velocity at the window's end ([`Acquisition::fit_with_end`]). The
/// end velocity's mean squared error is `var_p` for the parabola, `var_l + b^2` for the line
/// (`b` its bias). Their difference `D = v_p - v_l` has `E[D^2] = b^2 + var_p - var_l`
/// (nested least squares: `D` is uncorrelated with `v_l`), so the parabola's error is the
/// smaller when `D^2 > 2 var(D)`, and `D` is proportional to the acceleration: `|accel| >
/// sqrt(2)` of its standard errors (Akaike's criterion for one more term). At constant
/// velocity 16 % of windows pass it: their end fit is the parabola's, unbiased, with its wider
/// (and honest) standard errors.
pub const ACCEL_SIGMAS: f64 = std::f64::consts::SQRT_2;
/// Fewest inliers a parabola is fitted to.
const MIN_PARABOLA_POINTS: usize = 6;

/// The recent captures' range candidates and the fit over them; allocation-free after
/// construction.
#[derive(Debug, Clone)]
pub struct Acquisition {
    params: AcquisitionParams,
    points: VecDeque<Point>,
    /// Captures pushed so far (a capture with no candidate counts too).
    n_captures: u32,
    /// `(time, capture number)` of the captures in the window.
    captures: VecDeque<(f64, u32)>,
    histogram: Vec<f64>,
    /// Candidates within `2 tol_m` of this distance are left out (NaN: none).
    exclude_m: f64,
}

impl Acquisition {
    pub fn new(params: AcquisitionParams) -> Self {
        Self {
            params,
            points: VecDeque::with_capacity(MAX_POINTS),
            n_captures: 0,
            captures: VecDeque::with_capacity(1024),
            histogram: vec![0.0; MAX_BINS],
            exclude_m: f64::NAN,
        }
    }

    /// Forgets every capture (a time jump: what came before says nothing of now).
    pub fn clear(&mut self) {
        self.points.clear();
        self.captures.clear();
    }

    /// Adds one capture's candidates `(distance m, weight, SNR dB)` and drops what is older
    /// than the window.
    pub fn push(&mut self, t_s: f64, candidates: &[(f64, f64, f64)]) {
        let id = self.n_captures;
        self.n_captures = self.n_captures.wrapping_add(1);
        let t_min = t_s - self.params.window_s;
        while self.captures.front().is_some_and(|c| c.0 < t_min) || self.captures.len() >= 1024 {
            self.captures.pop_front();
        }
        while self.points.front().is_some_and(|p| p.t_s < t_min)
            || self.points.len() + candidates.len() > MAX_POINTS
        {
            self.points.pop_front();
        }
        self.captures.push_back((t_s, id));
        for &(z, w, s) in candidates {
            if z.is_finite() && w > 0.0 {
                self.points.push_back(Point {
                    t_s,
                    z_m: z,
                    weight: w,
                    snr_db: s,
                    capture: id,
                });
            }
        }
    }

    /// Time span the window covers, s (0 with fewer than two captures).
    pub fn span_s(&self) -> f64 {
        match (self.captures.front(), self.captures.back()) {
            (Some(a), Some(b)) => b.0 - a.0,
            _ => 0.0,
        }
    }

    /// The best line at `t_now` over distances in `[d_min, d_max]`, or None when no line
    /// gathers `min_support` of the window's captures. A static line nearer than `d_near_m`
    /// (a few bins after the LOS: where the radar's own floor bounce and mount echoes sit, in
    /// every capture, static whatever the robot does) gives way to the best line elsewhere
    /// when that one has the support too: at the start nothing tells a static target there
    /// from the radar's own echo, and a target farther out is the likelier thing to track.
    pub fn fit(&mut self, t_now: f64, d_min_m: f64, d_max_m: f64, d_near_m: f64) -> Option<Fit> {
        self.best_line(t_now, d_min_m, d_max_m, d_near_m)
            .map(|(fit, _)| fit)
    }

    /// [`fit`](Self::fit) and, for a filter to start from, the fit at the window's end: the
    /// parabola's distance and velocity when the line's inliers accelerate
    /// ([`ACCEL_SIGMAS`]), else the line again. `(line, end)`.
    pub fn fit_with_end(
        &mut self,
        t_now: f64,
        d_min_m: f64,
        d_max_m: f64,
        d_near_m: f64,
    ) -> Option<(Fit, Fit)> {
        let (line, exclude_m) = self.best_line(t_now, d_min_m, d_max_m, d_near_m)?;
        self.exclude_m = exclude_m;
        let end = self.at_window_end(t_now, line, 2.0 * self.params.tol_m);
        self.exclude_m = f64::NAN;
        Some((line, end))
    }

    /// [`fit`](Self::fit) and the distance whose candidates it left out (NaN: none).
    fn best_line(
        &mut self,
        t_now: f64,
        d_min_m: f64,
        d_max_m: f64,
        d_near_m: f64,
    ) -> Option<(Fit, f64)> {
        let first = self.fit_line(t_now, d_min_m, d_max_m)?;
        if first.d_m < d_near_m && first.v_mps.abs() < STATIC_MPS {
            self.exclude_m = first.d_m;
            let other = self.fit_line(t_now, d_min_m, d_max_m);
            self.exclude_m = f64::NAN;
            if let Some(other) = other {
                return Some((other, first.d_m));
            }
        }
        Some((first, f64::NAN))
    }

    /// Whether a candidate is left out of this fit (near the excluded static line).
    fn excluded(&self, z_m: f64) -> bool {
        (z_m - self.exclude_m).abs() <= 2.0 * self.params.tol_m // false for NaN: none
    }

    /// [`fit`](Self::fit) without the near-static preference.
    fn fit_line(&mut self, t_now: f64, d_min_m: f64, d_max_m: f64) -> Option<Fit> {
        let n_capt = self.captures.len();
        if n_capt < 4 || self.points.is_empty() {
            return None;
        }
        let (v0, a0) = self.hough(t_now, d_min_m, d_max_m)?;
        let tol = self.params.tol_m;
        let first = self.line_through(t_now, v0, a0, 2.0 * tol)?;
        let fit = self.line_through(t_now, first.v_mps, first.d_m, 2.0 * tol)?;
        let in_range = fit.d_m >= d_min_m - tol && fit.d_m <= d_max_m + tol;
        (fit.support >= self.params.min_support && in_range).then_some(fit)
    }

    /// The grid velocity and histogram position with the heaviest pair of bins.
    fn hough(&mut self, t_now: f64, d_min_m: f64, d_max_m: f64) -> Option<(f64, f64)> {
        let p = self.params;
        let span = self.span_s().max(1e-3);
        // step: |dv| span / 2 <= tol / 2
        // (clamped as floats: an infinite or NaN bound saturates instead of overflowing)
        let n_steps = (2.0 * p.max_speed_mps * span / p.tol_m)
            .ceil()
            .clamp(1.0, 400.0) as usize;
        let dv = 2.0 * p.max_speed_mps / n_steps as f64;
        let lo = d_min_m - p.tol_m;
        let n_bins = ((d_max_m - lo) / p.tol_m + 2.0)
            .ceil()
            .clamp(2.0, MAX_BINS as f64) as usize;
        let mut best: Option<(f64, f64, f64)> = None; // (score, v, a)
        for s in 0..=n_steps {
            let v = -p.max_speed_mps + dv * s as f64;
            let h = &mut self.histogram[..n_bins];
            h.fill(0.0);
            // (NaN: none; `excluded` borrows self, so the test is spelled out here)
            let (ex, ex_gate) = (self.exclude_m, 2.0 * p.tol_m);
            for q in self
                .points
                .iter()
                .filter(|q| ex.is_nan() || (q.z_m - ex).abs() > ex_gate)
            {
                // a = z - v (t - t_now): the candidate carried to the present
                let b = (q.z_m - v * (q.t_s - t_now) - lo) / p.tol_m;
                if b >= 0.0 && b < (n_bins - 1) as f64 {
                    h[b as usize] += q.weight;
                }
            }
            for b in 0..n_bins - 1 {
                let score = h[b] + h[b + 1];
                if best.is_none_or(|(s0, _, _)| score > s0) {
                    best = Some((score, v, lo + (b as f64 + 1.0) * p.tol_m));
                }
            }
        }
        best.filter(|b| b.0 > 0.0).map(|(_, v, a)| (v, a))
    }

    /// Weighted least squares `d = a + v (t - t_now)` through each capture's candidate nearest
    /// the line `(v, a)` within `gate_m`.
    fn line_through(&self, t_now: f64, v: f64, a: f64, gate_m: f64) -> Option<Fit> {
        // sums over inliers of w, w x, w x^2, w y, w x y, w snr (x = t - t_now, y = z)
        let (mut sw, mut sx, mut sxx, mut sy, mut sxy, mut ssnr) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut n_in = 0usize;
        self.for_each_nearest(t_now, v, a, gate_m, |q| {
            let x = q.t_s - t_now;
            sw += q.weight;
            sx += q.weight * x;
            sxx += q.weight * x * x;
            sy += q.weight * q.z_m;
            sxy += q.weight * x * q.z_m;
            ssnr += q.weight * q.snr_db;
            n_in += 1;
        });
        if n_in < 3 || sw <= 0.0 {
            return None;
        }
        // normal equations: v = (sw sxy - sx sy) / (sw sxx - sx^2), a = (sy - v sx) / sw
        let det = sw * sxx - sx * sx;
        let v_fit = if det > 1e-12 * sw * sw {
            (sw * sxy - sx * sy) / det
        } else {
            0.0
        };
        let a_fit = (sy - v_fit * sx) / sw;
        let resid_var = self.residual_var(t_now, v_fit, a_fit, gate_m);
        let x_mean = sx / sw;
        let sxx_c = (sxx / sw - x_mean * x_mean).max(1e-12);
        let n = n_in as f64;
        Some(Fit {
            d_m: a_fit,
            v_mps: v_fit.clamp(-self.params.max_speed_mps, self.params.max_speed_mps),
            // var(a) = s^2 (1/n + x_mean^2 / (n sxx_c)), var(v) = s^2 / (n sxx_c)
            d_std_m: (resid_var * (1.0 / n + x_mean * x_mean / (n * sxx_c))).sqrt(),
            v_std_mps: (resid_var / (n * sxx_c)).sqrt(),
            support: n / self.captures.len() as f64,
            snr_db: ssnr / sw,
        })
    }

    /// Calls `f(point)` for each capture's candidate nearest the line `d = a + v (t - t_now)`
    /// within `gate_m` (the first on ties; excluded candidates left out).
    fn for_each_nearest(&self, t_now: f64, v: f64, a: f64, gate_m: f64, mut f: impl FnMut(Point)) {
        let (pts, mut k) = (&self.points, 0usize);
        while k < pts.len() {
            // the points of one capture are contiguous
            let id = pts[k].capture;
            let mut nearest: Option<(f64, Point)> = None;
            while k < pts.len() && pts[k].capture == id {
                let q = pts[k];
                let r = (q.z_m - (a + v * (q.t_s - t_now))).abs();
                if r <= gate_m && !self.excluded(q.z_m) && nearest.is_none_or(|(r0, _)| r < r0) {
                    nearest = Some((r, q));
                }
                k += 1;
            }
            if let Some((_, q)) = nearest {
                f(q);
            }
        }
    }

    /// The line's distance and velocity, or the parabola's at `t_now` when the window's
    /// inliers of the line accelerate significantly ([`ACCEL_SIGMAS`]).
    fn at_window_end(&self, t_now: f64, line: Fit, gate_m: f64) -> Fit {
        match self.parabola(t_now, &line, gate_m) {
            Some(p) if p.accel_mps2.abs() >= ACCEL_SIGMAS * p.accel_std_mps2 => Fit {
                d_m: p.d_m,
                v_mps: p
                    .v_mps
                    .clamp(-self.params.max_speed_mps, self.params.max_speed_mps),
                d_std_m: p.d_std_m,
                v_std_mps: p.v_std_mps,
                ..line
            },
            _ => line,
        }
    }

    /// Weighted least squares `d = p0 + p1 u + p2 u^2`, `u = (t - t_now) / span`, through the
    /// line's inliers (each capture's candidate nearest it within `gate_m`): with moments
    /// `m_k = sum w u^k` and `b_k = sum w z u^k`, `p = M^-1 b` (`M_jk = m_(j+k)`); the
    /// covariance `s^2 (sum w / n) M^-1` (`s^2` the mean squared residual, `n - 3` degrees
    /// of freedom: the line's `var(v) = s^2 / (n sxx_c)` for two terms). None when the
    /// inliers are too few or `M` is singular.
    fn parabola(&self, t_now: f64, line: &Fit, gate_m: f64) -> Option<Parabola> {
        let span = self.span_s();
        let (v, a) = (line.v_mps, line.d_m);
        if span <= 0.0 {
            return None;
        }
        let (mut m, mut b, mut n) = ([0.0f64; 5], [0.0f64; 3], 0usize);
        self.for_each_nearest(t_now, v, a, gate_m, |q| {
            let u = (q.t_s - t_now) / span;
            let mut uk = q.weight;
            for k in 0..5 {
                m[k] += uk;
                if k < 3 {
                    b[k] += uk * q.z_m;
                }
                uk *= u;
            }
            n += 1;
        });
        if n < MIN_PARABOLA_POINTS {
            return None;
        }
        // the symmetric inverse by cofactors
        let c00 = m[2] * m[4] - m[3] * m[3];
        let c01 = m[2] * m[3] - m[1] * m[4];
        let c02 = m[1] * m[3] - m[2] * m[2];
        let c11 = m[0] * m[4] - m[2] * m[2];
        let c12 = m[1] * m[2] - m[0] * m[3];
        let c22 = m[0] * m[2] - m[1] * m[1];
        let det = m[0] * c00 + m[1] * c01 + m[2] * c02;
        // (NaN: a non-finite time or distance)
        if det.is_nan() || det <= 1e-9 * m[0] * m[0] * m[0] {
            return None;
        }
        let p0 = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det;
        let p1 = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det;
        let p2 = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det;
        let (mut ss, mut n_r) = (0.0, 0usize);
        self.for_each_nearest(t_now, v, a, gate_m, |q| {
            let u = (q.t_s - t_now) / span;
            let r = q.z_m - (p0 + u * (p1 + u * p2));
            ss += r * r;
            n_r += 1;
        });
        let scale = ss / (n_r - 3) as f64 * m[0] / n as f64 / det;
        Some(Parabola {
            d_m: p0,
            // d/dt = (p1 + 2 p2 u) / span at u = 0; d2/dt2 = 2 p2 / span^2
            v_mps: p1 / span,
            d_std_m: (scale * c00).sqrt(),
            v_std_mps: (scale * c11).sqrt() / span,
            accel_mps2: 2.0 * p2 / (span * span),
            accel_std_mps2: 2.0 * (scale * c22).sqrt() / (span * span),
        })
    }

    /// The fraction of the window's captures with a candidate within `2 tol_m` of the line
    /// `d = d_m + v_mps (t - t_now)` (0 with an empty window).
    pub fn line_support(&self, t_now: f64, d_m: f64, v_mps: f64) -> f64 {
        let gate_m = 2.0 * self.params.tol_m;
        let (pts, mut n_in, mut k) = (&self.points, 0usize, 0usize);
        while k < pts.len() {
            // the points of one capture are contiguous
            let id = pts[k].capture;
            let mut inlier = false;
            while k < pts.len() && pts[k].capture == id {
                inlier |= (pts[k].z_m - (d_m + v_mps * (pts[k].t_s - t_now))).abs() <= gate_m;
                k += 1;
            }
            n_in += usize::from(inlier);
        }
        n_in as f64 / self.captures.len().max(1) as f64
    }

    /// Mean squared residual of the nearest inlier per capture about the line.
    fn residual_var(&self, t_now: f64, v: f64, a: f64, gate_m: f64) -> f64 {
        let (mut s, mut n) = (0.0, 0usize);
        self.for_each_nearest(t_now, v, a, gate_m, |q| {
            let r = q.z_m - (a + v * (q.t_s - t_now));
            s += r * r;
            n += 1;
        });
        if n > 2 {
            s / (n - 2) as f64
        } else {
            gate_m * gate_m
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn acquisition() -> Acquisition {
        Acquisition::new(AcquisitionParams {
            window_s: 0.5,
            max_speed_mps: 3.0,
            tol_m: 0.1,
            min_support: 0.5,
        })
    }

    #[test]
    fn a_line_s_support_is_the_share_of_captures_it_explains() {
        // a target at 3 m receding at 1 m/s in 3 captures of 4 over 0.5 s, clutter at 4.6 m
        let mut acq = acquisition();
        let mut t = 0.0;
        for i in 0..63 {
            t = i as f64 * 0.008;
            let target = [(3.0 + t, 0.9, 10.0), (4.6, 0.4, 6.0)];
            acq.push(t, if i % 4 == 0 { &target[1..] } else { &target });
        }
        let d_now = 3.0 + t;
        assert!((acq.line_support(t, d_now, 1.0) - 0.75).abs() < 0.02);
        // 1.3 m/s off through the present: only the last ~0.15 s are within 2 tol (0.2 m)
        let off = acq.line_support(t, d_now, -0.3);
        assert!(off > 0.2 && off < 0.4, "{off}");
        assert_eq!(acq.line_support(t, 1.0, 0.0), 0.0);
        assert_eq!(acq.line_support(t, f64::NAN, 1.0), 0.0);
        assert_eq!(acquisition().line_support(0.0, 3.0, 0.0), 0.0);
    }

    #[test]
    fn fit_recovers_distance_and_velocity_of_a_moving_target_among_clutter() {
        for v_true in [-2.5, -0.8, 0.0, 1.0, 2.4] {
            let mut acq = acquisition();
            let mut t = 0.0;
            for i in 0..63 {
                t = i as f64 * 0.008;
                let d = 3.0 + v_true * t + 0.03 * ((i * 7919 % 13) as f64 / 6.0 - 1.0);
                // a weaker static reflector, a random false alarm, and the target, which is
                // missing from every third capture (its summed weight still the largest)
                let junk = 1.0 + (i * 31 % 17) as f64 * 0.3;
                let mut z = vec![4.6, junk];
                let mut w = vec![0.4, 0.5];
                if i % 3 != 0 {
                    z.push(d);
                    w.push(0.9);
                }
                let c: Vec<(f64, f64, f64)> =
                    z.iter().zip(&w).map(|(&z, &w)| (z, w, 20.0)).collect();
                acq.push(t, &c);
            }
            let fit = acq.fit(t, 0.2, 10.0, 0.0).expect("a fit");
            let d_now = 3.0 + v_true * t;
            assert!((fit.d_m - d_now).abs() < 0.05, "v {v_true}: {fit:?}");
            assert!((fit.v_mps - v_true).abs() < 0.2, "v {v_true}: {fit:?}");
            assert!(fit.support > 0.6);
        }
    }

    #[test]
    fn no_fit_without_support_and_clear_forgets() {
        let mut acq = acquisition();
        for i in 0..60 {
            let t = i as f64 * 0.008;
            // scattered false alarms only
            let z = [0.5 + (i * 7 % 29) as f64 * 0.25];
            acq.push(t, &[(z[0], 1.0, 10.0)]);
        }
        assert!(acq.fit(0.48, 0.2, 10.0, 0.0).is_none());
        acq.clear();
        assert_eq!(acq.span_s(), 0.0);
        assert!(acq.fit(0.48, 0.2, 10.0, 0.0).is_none());
    }

    /// 0.5 s of a target braking at 3 m/s^2 (from -1.6 m/s, or from -1 m/s after 0.2 s at
    /// constant velocity), 3 cm of range noise, clutter at 4.6 m, 125 captures/s; returns the
    /// acquisition, the window's end and the true distance and velocity there.
    fn braking_window(t_brake: f64, v0: f64) -> (Acquisition, f64, (f64, f64)) {
        let mut acq = acquisition();
        let d_at = |t: f64| {
            let tb = (t - t_brake).max(0.0);
            3.0 + v0 * t + 1.5 * tb * tb
        };
        let mut t = 0.0;
        for i in 0..63 {
            t = i as f64 * 0.008;
            let noise = 0.03 * ((i * 7919 % 13) as f64 / 6.0 - 1.0);
            acq.push(t, &[(d_at(t) + noise, 0.9, 12.0), (4.6, 0.4, 6.0)]);
        }
        (acq, t, (d_at(t), v0 + 3.0 * (t - t_brake)))
    }

    #[test]
    fn a_start_is_at_the_window_s_end_when_the_target_accelerates() {
        let (mut acq, t, (d_end, v_end)) = braking_window(0.0, -1.6);
        let (line, end) = acq.fit_with_end(t, 0.2, 10.0, 0.0).expect("a fit");
        assert_eq!(acq.fit(t, 0.2, 10.0, 0.0), Some(line));
        // the line's velocity is the window's mean, -0.86 m/s; the parabola's the end's
        assert!((line.v_mps - v_end).abs() > 0.6, "{line:?} vs {v_end}");
        assert!((end.v_mps - v_end).abs() < 0.15, "{end:?} vs {v_end}");
        assert!((end.d_m - d_end).abs() < 0.03, "{end:?} vs {d_end}");
        // an honest spread: wider than the line's, and covering the error
        assert!(end.v_std_mps > line.v_std_mps);
        assert!((end.v_mps - v_end).abs() < 3.0 * end.v_std_mps);
        assert_eq!((end.support, end.snr_db), (line.support, line.snr_db));
        // braking for the last 60 % of the window only: no parabola, but nearer than the line
        let (mut acq, t, (_, v_end)) = braking_window(0.2, -1.0);
        let (line, end) = acq.fit_with_end(t, 0.2, 10.0, 0.0).expect("a fit");
        assert!((end.v_mps - v_end).abs() < 0.5 * (line.v_mps - v_end).abs());
        // at constant velocity the start is the line (the acceleration is not significant)
        for v_true in [-1.0, 0.0, 1.5] {
            let mut acq = acquisition();
            let mut t = 0.0;
            for i in 0..63 {
                t = i as f64 * 0.008;
                let noise = 0.03 * ((i * 7919 % 13) as f64 / 6.0 - 1.0);
                acq.push(t, &[(3.0 + v_true * t + noise, 0.9, 12.0)]);
            }
            let (line, end) = acq.fit_with_end(t, 0.2, 10.0, 0.0).expect("a fit");
            assert_eq!(end, line, "v {v_true}");
        }
    }
}
