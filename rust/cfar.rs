//! Stage A: cell-averaging CFAR on the upsampled magnitude.
//!
//! Noise level by prefix sums (O(M) for any window size), candidates are local maxima above
//! `threshold * noise`, refined to sub-cell position by a parabola through the neighbours.

use crate::isa::{Isa, Kernel};
use crate::peak::parabolic_offset;
use crate::{check_finite, CoreError, CoreResult};
use num_complex::Complex64;

/// CFAR parameters in CIR bins (multiplied by the upsampling factor to get cells).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CfarParams {
    /// Guard bins per side.
    pub guard_bins: usize,
    /// Reference (training) bins per side.
    pub reference_bins: usize,
    /// Detection threshold on `a / noise` (linear amplitude ratio).
    pub threshold: f64,
    /// Centred moving-average length in cells (1: none).
    pub smoothing: usize,
}

impl CfarParams {
    /// Checks the parameters.
    pub fn validate(&self) -> CoreResult<()> {
        check_finite("threshold", self.threshold)?;
        if self.smoothing < 1 {
            return Err(CoreError::invalid(
                "smoothing",
                "an integer >= 1",
                self.smoothing,
            ));
        }
        Ok(())
    }
}

/// Candidate detections, in increasing cell order (structure of arrays).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Detections {
    /// Upsampled cell `k`.
    pub index: Vec<usize>,
    /// `(k + delta) / f`, bins.
    pub position_bins: Vec<f64>,
    /// `u[k]` (grid point).
    pub value: Vec<Complex64>,
    /// `a[k]` (smoothed magnitude).
    pub amplitude: Vec<f64>,
    /// `n[k]`.
    pub noise: Vec<f64>,
    /// `20 log10(a[k] / n[k])`.
    pub snr_db: Vec<f64>,
}

impl Detections {
    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// True if there is no candidate.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    fn clear(&mut self) {
        self.index.clear();
        self.position_bins.clear();
        self.value.clear();
        self.amplitude.clear();
        self.noise.clear();
        self.snr_db.clear();
    }
}

/// `a[k] = |u[k]|` into `out` (`sqrt(re^2 + im^2)`; no overflow for CIR-sized values).
pub fn magnitude_into(upsampled: &[Complex64], out: &mut Vec<f64>) {
    out.clear();
    out.extend(upsampled.iter().map(|z| (z.re * z.re + z.im * z.im).sqrt()));
}

/// Prefix sums `P[0] = 0`, `P[i+1] = P[i] + a[i]`.
fn prefix_into(a: &[f64], prefix: &mut Vec<f64>) {
    // sized once, then written in place (a push per cell stores the length every time)
    prefix.resize(a.len() + 1, 0.0);
    prefix[0] = 0.0;
    let mut acc = 0.0;
    for (p, &x) in prefix[1..].iter_mut().zip(a) {
        acc += x;
        *p = acc;
    }
}

/// Centred moving average of length `s`: window `[k - (s-1)/2, k + s/2]` clipped to
/// `[0, M-1]`, mean over the cells present. Uses `prefix` as scratch.
pub fn smooth_into(a: &[f64], s: usize, prefix: &mut Vec<f64>, out: &mut Vec<f64>) {
    let n = a.len();
    prefix_into(a, prefix);
    out.clear();
    let (back, ahead) = ((s.max(1) - 1) / 2, s.max(1) / 2);
    out.extend((0..n).map(|k| {
        let lo = k.saturating_sub(back);
        let hi = (k + ahead).min(n - 1);
        // mean = (P[hi+1] - P[lo]) / (hi - lo + 1)
        (prefix[hi + 1] - prefix[lo]) / (hi - lo + 1) as f64
    }));
}

/// The cells `[lo, hi)` whose two reference windows lie whole inside `[0, n)`: `k >= G + R`
/// and `k + G + R < n` (`lo >= hi`: none).
#[inline]
fn interior(g: usize, r: usize, n: usize) -> (usize, usize) {
    if r == 0 {
        return (0, 0); // no reference cells: the edge loop's rule (count 0: +inf)
    }
    let reach = g.saturating_add(r);
    (reach, n.saturating_sub(reach))
}

/// Cell `k`'s lagging `[k-G-R, k-G)` and leading `[k+G+1, k+G+R]` reference windows as
/// half-open index ranges clipped to `[0, n)`: `(lag_lo, lag_end, lead_lo, lead_end)`.
#[inline(always)]
fn windows(k: usize, g: usize, r: usize, n: usize) -> (usize, usize, usize, usize) {
    let (lag_lo, lag_end) = (k.saturating_sub(g.saturating_add(r)), k.saturating_sub(g));
    let lead_lo = k.saturating_add(g).saturating_add(1).min(n);
    let lead_end = k
        .saturating_add(g)
        .saturating_add(r)
        .saturating_add(1)
        .min(n);
    (lag_lo, lag_end, lead_lo, lead_end)
}

/// CA-CFAR noise: `n[k]` = mean of `a` over `[k-G-R, k-G-1]` and `[k+G+1, k+G+R]`, each clipped
/// to `[0, M-1]`, over all cells present; `+inf` if none. `prefix` is scratch.
pub fn noise_into(
    a: &[f64],
    guard_cells: usize,
    reference_cells: usize,
    prefix: &mut Vec<f64>,
    out: &mut Vec<f64>,
) {
    let n = a.len();
    prefix_into(a, prefix);
    out.resize(n, 0.0);
    let prefix = &prefix[..=n];
    let (g, r) = (guard_cells, reference_cells);
    // cells with both windows whole: straight-line loads, vectorised (the same expressions as
    // the edge loop below, so the same bits)
    let (lo, hi) = interior(g, r, n);
    if lo < hi {
        let (lag_lo, lag_end, lead_lo, lead_end) = windows(lo, g, r, n);
        let len = hi - lo;
        let ends = [lag_lo, lag_end, lead_lo, lead_end].map(|at| &prefix[at..at + len]);
        isa().run(InteriorNoise {
            ends,
            count: (2 * r) as f64,
            out: &mut out[lo..hi],
        });
    }
    for k in (0..lo.min(n)).chain(hi.max(lo)..n) {
        let (lag_lo, lag_end, lead_lo, lead_end) = windows(k, g, r, n);
        // mean = (P[lag_end] - P[lag_lo] + P[lead_end] - P[lead_lo]) / count (rounding can
        // leave a tiny negative: clipped at 0)
        let sum = (prefix[lag_end] - prefix[lag_lo]) + (prefix[lead_end] - prefix[lead_lo]);
        let count = (lag_end - lag_lo) + (lead_end - lead_lo);
        let mean = (sum / count as f64).max(0.0);
        out[k] = if count == 0 { f64::INFINITY } else { mean };
    }
}

/// CA-CFAR noise level of a magnitude (allocating wrapper of [`noise_into`]).
pub fn cfar_noise(magnitude: &[f64], guard_cells: usize, reference_cells: usize) -> Vec<f64> {
    let mut prefix = Vec::new();
    let mut out = Vec::new();
    noise_into(
        magnitude,
        guard_cells,
        reference_cells,
        &mut prefix,
        &mut out,
    );
    out
}

/// Reusable CFAR buffers: magnitude, smoothed magnitude, noise, prefix sums, detections.
#[derive(Debug, Clone, Default)]
pub struct CfarWorkspace {
    magnitude: Vec<f64>,
    smoothed: Vec<f64>,
    noise: Vec<f64>,
    prefix: Vec<f64>,
    smoothing: usize,
    guard_cells: usize,
    reference_cells: usize,
    /// Detections of the last [`run`](Self::run).
    pub detections: Detections,
}

impl CfarWorkspace {
    /// Empty workspace.
    pub fn new() -> Self {
        Self::default()
    }

    /// Unsmoothed magnitude `|u|` of the last run.
    pub fn magnitude(&self) -> &[f64] {
        &self.magnitude
    }

    /// Magnitude the detector used (smoothed if `smoothing > 1`).
    pub fn amplitude(&self) -> &[f64] {
        if self.smoothing > 1 {
            &self.smoothed
        } else {
            &self.magnitude
        }
    }

    /// Noise level of the last run.
    pub fn noise(&self) -> &[f64] {
        &self.noise
    }

    /// Runs CFAR on an upsampled CIR; results in [`detections`](Self::detections) and the
    /// accessors. Does not allocate once the buffers have grown to the input length.
    pub fn run(
        &mut self,
        upsampled: &[Complex64],
        factor: usize,
        params: &CfarParams,
    ) -> CoreResult<()> {
        self.prepare(upsampled, factor, params)?;
        self.detect(upsampled, factor, params.threshold);
        Ok(())
    }

    /// The first half of [`run`](Self::run): magnitude, smoothing and the CA noise level.
    pub fn prepare(
        &mut self,
        upsampled: &[Complex64],
        factor: usize,
        params: &CfarParams,
    ) -> CoreResult<()> {
        if factor < 1 {
            return Err(CoreError::invalid("factor", "an integer >= 1", factor));
        }
        params.validate()?;
        let guard = params.guard_bins.checked_mul(factor).ok_or_else(|| {
            CoreError::invalid(
                "guard_bins",
                "guard_bins * factor to fit",
                params.guard_bins,
            )
        })?;
        let reference = params.reference_bins.checked_mul(factor).ok_or_else(|| {
            CoreError::invalid(
                "reference_bins",
                "reference_bins * factor to fit",
                params.reference_bins,
            )
        })?;
        magnitude_into(upsampled, &mut self.magnitude);
        self.smoothing = params.smoothing;
        if params.smoothing > 1 {
            smooth_into(
                &self.magnitude,
                params.smoothing,
                &mut self.prefix,
                &mut self.smoothed,
            );
        }
        let a: &[f64] = if params.smoothing > 1 {
            &self.smoothed
        } else {
            &self.magnitude
        };
        noise_into(a, guard, reference, &mut self.prefix, &mut self.noise);
        self.guard_cells = guard;
        self.reference_cells = reference;
        Ok(())
    }

    /// Masking: where one reference window's mean exceeds `ratio` times the other's (a strong
    /// echo, or the LOS, on that side), the noise level is the other window's mean alone, the
    /// side without the interferer; elsewhere it stays the cell average. This is the
    /// mean-ratio test of variability-index CFAR (Smith and Varshney): in homogeneous noise
    /// it is CA-CFAR (the ratio of two 24-cell means rarely exceeds 4), and a target a few
    /// bins from a stronger one, the LOS included, is no longer measured against it. Call
    /// between [`prepare`](Self::prepare) and [`detect`](Self::detect); `ratio <= 1` or NaN
    /// changes nothing.
    pub fn choose_sides(&mut self, ratio: f64) {
        // (NaN compares false: off)
        if ratio.is_nan() || ratio <= 1.0 {
            return;
        }
        let n = self.noise.len();
        let (g, r) = (self.guard_cells, self.reference_cells);
        // (the prefix sums of the amplitude prepare left; none before prepare)
        let Some(p) = self.prefix.get(..=n) else {
            return;
        };
        // cells with both windows whole: straight-line loads and selects, vectorised (the
        // same expressions as `side_noise`, so the same bits)
        let (lo, hi) = interior(g, r, n);
        if lo < hi {
            let (lag_lo, lag_end, lead_lo, lead_end) = windows(lo, g, r, n);
            let len = hi - lo;
            let ends = [lag_lo, lag_end, lead_lo, lead_end].map(|at| &p[at..at + len]);
            isa().run(InteriorSides {
                ends,
                count: r as f64,
                ratio,
                noise: &mut self.noise[lo..hi],
            });
        }
        for k in (0..lo.min(n)).chain(hi.max(lo)..n) {
            let (lag_lo, lag_end, lead_lo, lead_end) = windows(k, g, r, n);
            if lag_end == lag_lo || lead_end == lead_lo {
                continue; // one side only: CA already is that side
            }
            // window sums from the prefix sums (clamped at 0 against rounding), and sizes
            let lag = ((p[lag_end] - p[lag_lo]).max(0.0), (lag_end - lag_lo) as f64);
            let lead = (
                (p[lead_end] - p[lead_lo]).max(0.0),
                (lead_end - lead_lo) as f64,
            );
            self.noise[k] = side_noise(self.noise[k], ratio, lag, lead);
        }
    }

    /// Masking in a tracked echo's gate: the strongest local maximum `k` of cells `[lo, hi]`
    /// (clipped; first on ties) is the tracked echo's peak; where the louder of its reference
    /// windows holds an echo stronger than it (`max a > a[k]` there), its noise level is the
    /// quieter window's mean, if its amplitude is at least `min_amplitude` (what the tracked
    /// echo has had: a masked echo keeps its strength, while junk in the gate of a track that
    /// has lost its echo is weaker). A stronger echo a few bins away (a reflector nearer by,
    /// the LOS) would otherwise raise the level and hide the tracked one. Only that one cell
    /// changes: the other cells of the gate lie on the tracked echo's own skirt (the echo is
    /// in their reference windows), and lowering their level would make detections of them.
    /// Call before [`detect`](Self::detect).
    pub fn smallest_of_in(&mut self, lo: usize, hi: usize, min_amplitude: f64) {
        let a: &[f64] = if self.smoothing > 1 {
            &self.smoothed
        } else {
            &self.magnitude
        };
        let n = self.noise.len();
        let mut peak: Option<usize> = None;
        // interior local maxima only (a[k] >= a[k-1], a[k] > a[k+1]), as detect takes them
        for k in lo.max(1)..hi.saturating_add(1).min(n.saturating_sub(1)) {
            let is_max = a[k] >= a[k - 1] && a[k] > a[k + 1];
            if is_max && peak.is_none_or(|j| a[k] > a[j]) {
                peak = Some(k);
            }
        }
        // (NaN min_amplitude: nothing is unmasked)
        let Some(k) = peak.filter(|&k| a[k] >= min_amplitude) else {
            return;
        };
        let (lag_lo, lag_end, lead_lo, lead_end) =
            windows(k, self.guard_cells, self.reference_cells, n);
        if lag_end == lag_lo || lead_end == lead_lo {
            return; // one side only: CA already is that side
        }
        // means S_lag / n_lag, S_lead / n_lead; the louder side's window
        let p = &self.prefix;
        let lag = (p[lag_end] - p[lag_lo]).max(0.0) / (lag_end - lag_lo) as f64;
        let lead = (p[lead_end] - p[lead_lo]).max(0.0) / (lead_end - lead_lo) as f64;
        let (quiet, loud) = if lag <= lead {
            (lag, &a[lead_lo..lead_end])
        } else {
            (lead, &a[lag_lo..lag_end])
        };
        if loud.iter().any(|&x| x > a[k]) {
            self.noise[k] = quiet;
        }
    }

    /// The second half of [`run`](Self::run): candidates are local maxima above
    /// `threshold * noise`, refined by a parabola.
    pub fn detect(&mut self, upsampled: &[Complex64], factor: usize, threshold: f64) {
        let a: &[f64] = if self.smoothing > 1 {
            &self.smoothed
        } else {
            &self.magnitude
        };
        let det = &mut self.detections;
        det.clear();
        let n = a.len();
        let f = factor as f64;
        for k in 1..n.saturating_sub(1) {
            let (left, centre, right) = (a[k - 1], a[k], a[k + 1]);
            // candidate: a[k] >= a[k-1], a[k] > a[k+1], a[k] > threshold * n[k]
            if centre >= left && centre > right && centre > threshold * self.noise[k] {
                det.index.push(k);
                // position = (k + delta) / f
                det.position_bins
                    .push((k as f64 + parabolic_offset(left, centre, right)) / f);
                det.value.push(upsampled[k]);
                det.amplitude.push(centre);
                det.noise.push(self.noise[k]);
                // SNR = 20 log10(a / n)
                det.snr_db.push(20.0 * (centre / self.noise[k]).log10());
            }
        }
    }
}

/// The instruction-set path of the interior loops: the process's (rust/isa.rs; every path
/// gives the same bits), the baseline if `UWBPHASE_ISA` is invalid (the filter reports that).
fn isa() -> Isa {
    Isa::selected().unwrap_or(Isa::Baseline)
}

/// The interior cells' noise: `n[k] = max((P[lag_end] - P[lag_lo] + P[lead_end] -
/// P[lead_lo]) / count, 0)`, `ends` the four prefix-sum slices aligned with `out`.
struct InteriorNoise<'a> {
    ends: [&'a [f64]; 4],
    count: f64,
    out: &'a mut [f64],
}

impl Kernel for InteriorNoise<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let n = self.out.len();
        let [a, b, c, d] = self.ends.map(|e| &e[..n]);
        for (i, o) in self.out.iter_mut().enumerate() {
            let sum = (b[i] - a[i]) + (d[i] - c[i]);
            *o = (sum / self.count).max(0.0);
        }
    }
}

/// The interior cells' side test ([`side_noise`], both windows of `count` cells).
struct InteriorSides<'a> {
    ends: [&'a [f64]; 4],
    count: f64,
    ratio: f64,
    noise: &'a mut [f64],
}

impl Kernel for InteriorSides<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let n = self.noise.len();
        let [a, b, c, d] = self.ends.map(|e| &e[..n]);
        let (count, ratio) = (self.count, self.ratio);
        for (i, noise) in self.noise.iter_mut().enumerate() {
            let s_lag = (b[i] - a[i]).max(0.0);
            let s_lead = (d[i] - c[i]).max(0.0);
            *noise = side_noise(*noise, ratio, (s_lag, count), (s_lead, count));
        }
    }
}

/// The side test of [`CfarWorkspace::choose_sides`] for one cell with both windows non-empty,
/// `(sum, size)` each: the means compared as `S_lead n_lag > ratio S_lag n_lead` (no
/// division): a heavy leading side gives the lagging mean, the mirror test the leading one,
/// otherwise the cell average `ca` stays. Selects, not branches, so the interior loop
/// vectorises.
#[inline(always)]
fn side_noise(ca: f64, ratio: f64, lag: (f64, f64), lead: (f64, f64)) -> f64 {
    let ((s_lag, n_lag), (s_lead, n_lead)) = (lag, lead);
    let lead_heavy = s_lead * n_lag > ratio * s_lag * n_lead;
    let lag_heavy = s_lag * n_lead > ratio * s_lead * n_lag;
    let (lag_mean, lead_mean) = (s_lag / n_lag, s_lead / n_lead);
    if lead_heavy {
        lag_mean
    } else if lag_heavy {
        lead_mean
    } else {
        ca
    }
}

/// CA-CFAR detection on an upsampled CIR (allocating wrapper of [`CfarWorkspace::run`]).
pub fn cfar_detect(
    upsampled: &[Complex64],
    factor: usize,
    params: &CfarParams,
) -> CoreResult<Detections> {
    let mut ws = CfarWorkspace::new();
    ws.run(upsampled, factor, params)?;
    Ok(ws.detections)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force_noise(a: &[f64], g: usize, r: usize) -> Vec<f64> {
        let n = a.len() as i64;
        (0..n)
            .map(|k| {
                let cells: Vec<f64> = ((k - g as i64 - r as i64)..=(k - g as i64 - 1))
                    .chain((k + g as i64 + 1)..=(k + g as i64 + r as i64))
                    .filter(|&i| (0..n).contains(&i))
                    .map(|i| a[i as usize])
                    .collect();
                if cells.is_empty() {
                    f64::INFINITY
                } else {
                    cells.iter().sum::<f64>() / cells.len() as f64
                }
            })
            .collect()
    }

    #[test]
    fn the_side_without_a_strong_echo_sets_the_noise() {
        let mut a: Vec<f64> = (0..200)
            .map(|k| 1.0 + 0.1 * ((k * 37 % 11) as f64))
            .collect();
        a[40] = 500.0; // the LOS
        let u: Vec<Complex64> = a.iter().map(|&x| Complex64::new(x, 0.0)).collect();
        let params = CfarParams {
            guard_bins: 1,
            reference_bins: 6,
            threshold: 1.7,
            smoothing: 1,
        };
        let mut ws = CfarWorkspace::new();
        ws.prepare(&u, 4, &params).unwrap();
        let ca = ws.noise().to_vec();
        ws.choose_sides(4.0);
        let (g, r): (usize, usize) = (4, 24);
        let mean = |lo: usize, hi: usize| a[lo..hi].iter().sum::<f64>() / (hi - lo) as f64;
        for (k, &ca_k) in ca.iter().enumerate() {
            let (lag_lo, lag_hi) = (k.saturating_sub(g + r), k.saturating_sub(g));
            let (lead_lo, lead_hi) = ((k + g + 1).min(200), (k + g + r + 1).min(200));
            let expect = if lag_hi > lag_lo && lead_hi > lead_lo {
                let (x, y) = (mean(lag_lo, lag_hi), mean(lead_lo, lead_hi));
                if x.max(y) > 4.0 * x.min(y) {
                    x.min(y)
                } else {
                    ca_k
                }
            } else {
                ca_k
            };
            assert!((ws.noise()[k] - expect).abs() < 1e-9, "cell {k}");
        }
        // the LOS no longer raises the noise a few bins after (or before) it
        assert!(ws.noise()[52] < 0.2 * ca[52] && ws.noise()[28] < 0.2 * ca[28]);
        // homogeneous noise: unchanged
        assert_eq!(ws.noise()[150], ca[150]);
    }

    #[test]
    fn a_tracked_echo_beside_a_stronger_one_is_unmasked_only_at_its_peak() {
        // a floor of 1, a strong echo at cell 60 (amplitude 20) and the tracked one at 76
        // (8, four bins later: the strong one in its lagging window), each 3 cells wide
        let mut a = vec![1.0; 200];
        for (c, h) in [(60usize, 20.0), (76, 8.0)] {
            a[c - 1] = 0.6 * h;
            a[c] = h;
            a[c + 1] = 0.5 * h;
        }
        let u: Vec<Complex64> = a.iter().map(|&x| Complex64::new(x, 0.0)).collect();
        let params = CfarParams {
            guard_bins: 1,
            reference_bins: 6,
            threshold: 1.7,
            smoothing: 1,
        };
        let mut ws = CfarWorkspace::new();
        ws.prepare(&u, 4, &params).unwrap();
        ws.choose_sides(4.0);
        let before = ws.noise().to_vec();
        // too weak for what the track had: nothing changes
        ws.smallest_of_in(70, 82, 9.0);
        assert_eq!(ws.noise(), &before[..]);
        ws.smallest_of_in(70, 82, 4.0);
        for (k, (&x, &y)) in ws.noise().iter().zip(&before).enumerate() {
            if k == 76 {
                // the leading window alone: the floor
                assert!((x - 1.0).abs() < 1e-12 && y > 1.5, "{x} {y}");
            } else {
                assert_eq!(x, y, "cell {k}");
            }
        }
        // no stronger echo beside the peak (the gate around the strong one): unchanged
        ws.prepare(&u, 4, &params).unwrap();
        let ca = ws.noise().to_vec();
        ws.smallest_of_in(55, 65, 0.0);
        assert_eq!(ws.noise(), &ca[..]);
    }

    #[test]
    fn noise_equals_brute_force_mean() {
        let a: Vec<f64> = (0..197)
            .map(|k| 1.0 + ((k as f64) * 0.37).sin().abs() * 3.0)
            .collect();
        for &(g, r) in &[(0, 1), (8, 16), (3, 0), (100, 200), (0, 500), (2, 5)] {
            let fast = cfar_noise(&a, g, r);
            let slow = brute_force_noise(&a, g, r);
            for (x, y) in fast.iter().zip(&slow) {
                if y.is_infinite() {
                    assert!(x.is_infinite());
                } else {
                    assert!((x - y).abs() <= 1e-12 * y.abs(), "g={g} r={r}: {x} vs {y}");
                }
            }
        }
    }

    /// The per-cell loops of the noise and the side test as they were before the interior
    /// fast paths (every cell through `windows`).
    fn per_cell_noise_and_sides(a: &[f64], g: usize, r: usize, ratio: f64) -> Vec<f64> {
        let n = a.len();
        let mut p = vec![0.0; n + 1];
        for k in 0..n {
            p[k + 1] = p[k] + a[k];
        }
        (0..n)
            .map(|k| {
                let (lag_lo, lag_end, lead_lo, lead_end) = windows(k, g, r, n);
                let sum = (p[lag_end] - p[lag_lo]) + (p[lead_end] - p[lead_lo]);
                let count = (lag_end - lag_lo) + (lead_end - lead_lo);
                let ca = if count == 0 {
                    f64::INFINITY
                } else {
                    (sum / count as f64).max(0.0)
                };
                if lag_end == lag_lo || lead_end == lead_lo || ratio.is_nan() || ratio <= 1.0 {
                    return ca;
                }
                let (s_lag, n_lag) = ((p[lag_end] - p[lag_lo]).max(0.0), (lag_end - lag_lo) as f64);
                let (s_lead, n_lead) = (
                    (p[lead_end] - p[lead_lo]).max(0.0),
                    (lead_end - lead_lo) as f64,
                );
                if s_lead * n_lag > ratio * s_lag * n_lead {
                    s_lag / n_lag
                } else if s_lag * n_lead > ratio * s_lead * n_lag {
                    s_lead / n_lead
                } else {
                    ca
                }
            })
            .collect()
    }

    #[test]
    fn interior_fast_paths_give_the_per_cell_bits() {
        for n in [0, 1, 7, 40, 61, 200, 333] {
            // a floor with strong echoes, so that both sides get chosen somewhere
            let a: Vec<f64> = (0..n)
                .map(|k| {
                    let x = k as f64;
                    0.3 + (x * 0.61).sin().abs() + if k % 37 == 5 { 80.0 } else { 0.0 }
                })
                .collect();
            let u: Vec<Complex64> = a.iter().map(|&x| Complex64::new(0.0, x)).collect();
            for (guard, reference) in [(1, 6), (0, 1), (2, 0), (0, 0), (3, 40), (30, 30)] {
                for ratio in [0.0, 1.5, 4.0] {
                    let params = CfarParams {
                        guard_bins: guard,
                        reference_bins: reference,
                        threshold: 1.7,
                        smoothing: 1,
                    };
                    let mut ws = CfarWorkspace::new();
                    ws.prepare(&u, 4, &params).unwrap();
                    ws.choose_sides(ratio);
                    let magnitude = ws.magnitude().to_vec();
                    let expect =
                        per_cell_noise_and_sides(&magnitude, 4 * guard, 4 * reference, ratio);
                    let same = ws
                        .noise()
                        .iter()
                        .zip(&expect)
                        .all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(
                        same && ws.noise().len() == n,
                        "n {n} g {guard} r {reference} ratio {ratio}"
                    );
                }
            }
        }
        // before prepare: nothing to do, no panic
        CfarWorkspace::new().choose_sides(4.0);
    }

    #[test]
    fn single_strong_peak_detected_at_fractional_position_with_snr() {
        // flat noise floor 1, a parabolic peak with vertex at cell 100.25 and height 50
        let mut u = vec![Complex64::new(1.0, 0.0); 197];
        let vertex = 100.25;
        for (k, z) in u.iter_mut().enumerate().take(103).skip(98) {
            let x = k as f64 - vertex;
            *z = Complex64::new(0.0, (50.0 - 10.0 * x * x).max(1.0));
        }
        let params = CfarParams {
            guard_bins: 2,
            reference_bins: 4,
            threshold: 3.0,
            smoothing: 1,
        };
        let det = cfar_detect(&u, 4, &params).unwrap();
        assert_eq!(det.len(), 1);
        assert_eq!(det.index[0], 100);
        assert!((det.position_bins[0] - vertex / 4.0).abs() < 1e-12);
        let a = 50.0 - 10.0 * 0.25 * 0.25;
        assert_eq!(det.amplitude[0], a);
        // reference cells (guard 8, reference 16 per side) are all at the floor 1
        assert!((det.noise[0] - 1.0).abs() < 1e-12);
        assert!((det.snr_db[0] - 20.0 * a.log10()).abs() < 1e-10);
        assert_eq!(det.value[0], u[100]);
    }

    #[test]
    fn smoothing_is_a_clipped_centred_mean() {
        let a = [1.0, 2.0, 3.0, 4.0, 10.0];
        let mut prefix = Vec::new();
        let mut out = Vec::new();
        // s = 3: windows [k-1, k+1]
        smooth_into(&a, 3, &mut prefix, &mut out);
        assert_eq!(out, vec![1.5, 2.0, 3.0, 17.0 / 3.0, 7.0]);
        // s = 2: windows [k, k+1]
        smooth_into(&a, 2, &mut prefix, &mut out);
        assert_eq!(out, vec![1.5, 2.5, 3.5, 7.0, 10.0]);
        smooth_into(&a, 1, &mut prefix, &mut out);
        assert_eq!(out, a.to_vec());
    }

    #[test]
    fn no_reference_cells_never_detects() {
        let mut u = vec![Complex64::new(0.1, 0.0); 20];
        u[10] = Complex64::new(100.0, 0.0);
        let params = CfarParams {
            guard_bins: 1,
            reference_bins: 0,
            threshold: 1.0,
            smoothing: 1,
        };
        assert!(cfar_detect(&u, 1, &params).unwrap().is_empty());
        let bad = CfarParams {
            smoothing: 0,
            ..params
        };
        assert!(cfar_detect(&u, 1, &bad).is_err());
        assert!(cfar_detect(&u, 0, &params).is_err());
    }
}
