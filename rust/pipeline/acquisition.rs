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

/// A fitted line slower than this is static, m/s.
pub const STATIC_MPS: f64 = 0.1;
/// Most points the window keeps (16 candidates x 512 captures: > 4 s at 125 captures/s).
const MAX_POINTS: usize = 8192;
/// Histogram bins (covers 0.05 m bins up to ~100 m; farther distances are clipped).
const MAX_BINS: usize = 2048;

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
        let first = self.fit_line(t_now, d_min_m, d_max_m)?;
        if first.d_m < d_near_m && first.v_mps.abs() < STATIC_MPS {
            self.exclude_m = first.d_m;
            let other = self.fit_line(t_now, d_min_m, d_max_m);
            self.exclude_m = f64::NAN;
            if other.is_some() {
                return other;
            }
        }
        Some(first)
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
        let mut k = 0usize;
        let pts = &self.points;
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
                let x = q.t_s - t_now;
                sw += q.weight;
                sx += q.weight * x;
                sxx += q.weight * x * x;
                sy += q.weight * q.z_m;
                sxy += q.weight * x * q.z_m;
                ssnr += q.weight * q.snr_db;
                n_in += 1;
            }
        }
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
        let pts = &self.points;
        let mut k = 0usize;
        while k < pts.len() {
            let id = pts[k].capture;
            let mut best = f64::INFINITY;
            while k < pts.len() && pts[k].capture == id {
                let r = pts[k].z_m - (a + v * (pts[k].t_s - t_now));
                if r.abs() < best.abs() && !self.excluded(pts[k].z_m) {
                    best = r;
                }
                k += 1;
            }
            if best.abs() <= gate_m {
                s += best * best;
                n += 1;
            }
        }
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
}
