//! Stage A's merged echoes: two reflections within a pulse width of each other (a reflector
//! just in front of the target, the radar's floor bounce beside a near target) make one CFAR
//! peak, and its parabolic position lies between them, pulled toward the stronger: capture
//! after capture the same 10-20 cm bias, which the range term turns into a drift.
//!
//! With a running track, a qualifying peak in its range gate, wider at half maximum than
//! [`WIDE_PEAK_RATIO`] single pulses (or than the tracked echo's own width) and far enough
//! from the LOS, is fitted with two pulses ([`two_pulse_fit`]); if both fitted pulses would
//! pass the CFAR threshold on their own, they replace the peak as two detections (position,
//! complex amplitude, SNR), and the one farther from the prediction, like a wide peak left
//! whole, stays out of the range term ([`MergedEchoes::is_merged`]). The single pulse's width
//! is learned per channel from the LOS's leading side (nothing arrives before the direct
//! path), so no pulse shape is assumed beyond a Gaussian main lobe of that width.
//! docs/robustness.md has the measurements.

use crate::cfar::{CfarWorkspace, Detections};
use crate::math::{ema_step, ema_weight};
use crate::peak::parabolic_offset;
use crate::Complex64;

/// A peak wider at half maximum than this many single-pulse widths is fitted with two pulses.
pub const WIDE_PEAK_RATIO: f64 = 1.35;
/// The two fitted pulses lie at least this many pulse sigmas apart (closer, two pulses and one
/// wider pulse cannot be told apart in noise).
pub const MIN_SEPARATION_SIGMAS: f64 = 1.25;
/// The weaker fitted pulse has at least this fraction of the stronger's amplitude (a weaker
/// one is the template's misfit of a single pulse, or noise, as often as an echo).
pub const MIN_AMPLITUDE_RATIO: f64 = 0.25;
/// Each fitted pulse lies within this many sigmas of the merged peak (beyond, the two would
/// be resolved peaks).
pub const SEARCH_SIGMAS: f64 = 2.5;
/// The Gaussian template is cut at this many sigmas.
pub const TEMPLATE_SIGMAS: f64 = 2.5;
/// Time constant of the learned pulse width, s (20 captures per channel at 62.5 per channel).
pub const WIDTH_TAU_S: f64 = 0.32;
/// The tracked echo's own width is the mean over this many first hits per channel of a track
/// (then held: a mean that kept learning would learn the merged widths it is to catch). A count
/// of hits, not a time: it sets the mean's precision (its scatter over `sqrt(n)` widths), and
/// the width does not change with time.
pub const TRACK_WIDTH_HITS: u32 = 50;
/// The fit runs only for a learned sigma within these bounds, upsampled cells (a template
/// narrower than a cell has no shape; a very wide one is no pulse of a UWB radar).
const MIN_SIGMA_CELLS: f64 = 1.0;
const MAX_SIGMA_CELLS: f64 = 16.0;
/// `sigma = hwhm / sqrt(2 ln 2)` for a Gaussian.
const HWHM_PER_SIGMA: f64 = 1.177_410_022_515_474_7;

/// Half-width at half maximum of the peak at `cell` on its leading (earlier) side, in cells
/// from `centre` (the refined peak position, cells): the half-maximum crossing `x` is
/// interpolated linearly between the last cell below and the first at or above `h = a[cell] /
/// 2`; NaN if no cell below is found within `max_cells`.
pub fn leading_half_width_cells(a: &[f64], cell: usize, centre: f64, max_cells: usize) -> f64 {
    let h = 0.5 * a[cell];
    let stop = cell.saturating_sub(max_cells);
    let mut k = cell;
    while k > stop && a[k] >= h {
        k -= 1;
    }
    if a[k] >= h {
        return f64::NAN;
    }
    // a[k] < h <= a[k+1]: x = k + (h - a[k]) / (a[k+1] - a[k])
    centre - (k as f64 + (h - a[k]) / (a[k + 1] - a[k]))
}

/// Full width at half maximum of the peak at `cell`, cells: both crossings interpolated as in
/// [`leading_half_width_cells`]; infinite if either side stays above half within `max_cells`
/// (the peak sits on a stronger one's flank, or a neighbour is not resolved from it).
pub fn full_width_cells(a: &[f64], cell: usize, max_cells: usize) -> f64 {
    let h = 0.5 * a[cell];
    let n = a.len();
    let (stop_lo, stop_hi) = (
        cell.saturating_sub(max_cells),
        (cell + max_cells).min(n - 1),
    );
    let mut lo = cell;
    while lo > stop_lo && a[lo] >= h {
        lo -= 1;
    }
    let mut hi = cell;
    while hi < stop_hi && a[hi] >= h {
        hi += 1;
    }
    if a[lo] >= h || a[hi] >= h {
        return f64::INFINITY;
    }
    let x_lo = lo as f64 + (h - a[lo]) / (a[lo + 1] - a[lo]);
    let x_hi = hi as f64 - (h - a[hi]) / (a[hi - 1] - a[hi]);
    x_hi - x_lo
}

/// One fitted pulse: position (cells, refined), its grid cell and complex amplitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulse {
    pub cell: usize,
    pub position_cells: f64,
    pub amplitude: Complex64,
}

/// Scratch of the fit (kept between captures: no allocation once grown).
#[derive(Debug, Clone, Default)]
pub struct FitScratch {
    template: Vec<f64>,
    autocorr: Vec<f64>,
    corr: Vec<Complex64>,
}

/// Least squares of two Gaussian pulses (sigma `sigma_cells`) to the complex upsampled CIR
/// `u` about the merged peak at `c`.
///
/// With `g` the template, `r_i = sum_j g_j u_{i+j}` its correlation at cell `i`, `E = sum g^2`
/// and `R_s = sum_j g_j g_{j+s}`, the pulses at `i1 < i2` (`s = i2 - i1`) have the amplitudes
/// `a1 = (E r1 - R_s r2) / (E^2 - R_s^2)`, `a2 = (E r2 - R_s r1) / (E^2 - R_s^2)` and explain
/// the energy `Q = Re(conj(a1) r1 + conj(a2) r2)`. The pair maximising `Q` with `i1 <= c <=
/// i2`, `s >= MIN_SEPARATION_SIGMAS sigma`, each within `SEARCH_SIGMAS sigma` of `c`, is
/// refined by a parabola through `Q` at each position's neighbours. None if the cells needed
/// leave `u`, the sigma is out of bounds, or the best pair explains no more than one pulse.
pub fn two_pulse_fit(
    u: &[Complex64],
    c: usize,
    sigma_cells: f64,
    s: &mut FitScratch,
) -> Option<(Pulse, Pulse)> {
    if !(MIN_SIGMA_CELLS..=MAX_SIGMA_CELLS).contains(&sigma_cells) {
        return None;
    }
    let half = (TEMPLATE_SIGMAS * sigma_cells).ceil() as usize;
    let search = (SEARCH_SIGMAS * sigma_cells).ceil() as usize;
    let min_sep = (MIN_SEPARATION_SIGMAS * sigma_cells).ceil() as usize;
    // positions c - search - 1 ..= c + search + 1 (the outer ones for the refinement)
    let reach = search + 1 + half;
    if c < reach || c + reach >= u.len() {
        return None;
    }
    let first = c - search - 1;
    let m = 2 * search + 3;
    // g_j = exp(-(j / sigma)^2 / 2), j = -half..=half
    s.template.clear();
    s.template.extend((0..=2 * half).map(|j| {
        let x = (j as f64 - half as f64) / sigma_cells;
        (-0.5 * x * x).exp()
    }));
    let g = &s.template;
    s.autocorr.clear();
    s.autocorr.extend((0..m).map(|lag| {
        let lag = lag.min(g.len());
        g[..g.len() - lag]
            .iter()
            .zip(&g[lag..])
            .map(|(a, b)| a * b)
            .sum::<f64>()
    }));
    s.corr.clear();
    s.corr.extend((0..m).map(|i| {
        let start = first + i - half;
        g.iter()
            .zip(&u[start..start + g.len()])
            .fold(Complex64::new(0.0, 0.0), |acc, (gj, uj)| acc + uj * *gj)
    }));
    let (e, r, rr) = (s.autocorr[0], &s.corr, &s.autocorr);
    let pair = |i1: usize, i2: usize| -> (f64, Complex64, Complex64) {
        let rs = rr[i2.abs_diff(i1)];
        let det = e * e - rs * rs;
        if det.is_nan() || det <= 0.0 {
            return (f64::NEG_INFINITY, r[i1], r[i2]);
        }
        let a1 = (r[i1] * e - r[i2] * rs) / det;
        let a2 = (r[i2] * e - r[i1] * rs) / det;
        ((a1.conj() * r[i1] + a2.conj() * r[i2]).re, a1, a2)
    };
    // the merged peak is index search + 1
    let centre = search + 1;
    let mut best = (f64::NEG_INFINITY, 0, 0);
    for i1 in 1..=centre {
        for i2 in centre.max(i1 + min_sep)..=2 * search + 1 {
            let q = pair(i1, i2).0;
            if q > best.0 {
                best = (q, i1, i2);
            }
        }
    }
    let (q, i1, i2) = best;
    // one pulse explains |r_i|^2 / E at its best cell
    let single = r.iter().map(|z| z.norm_sqr()).fold(0.0, f64::max) / e;
    if q.is_nan() || q <= single {
        return None;
    }
    let (_, a1, a2) = pair(i1, i2);
    let qa = |d1: isize, d2: isize| pair(i1.wrapping_add_signed(d1), i2.wrapping_add_signed(d2)).0;
    let (d1, d2) = vertex_2d(
        [qa(-1, -1), qa(-1, 0), qa(-1, 1)],
        [qa(0, -1), q, qa(0, 1)],
        [qa(1, -1), qa(1, 0), qa(1, 1)],
    );
    let pulse = |i: usize, d: f64, a: Complex64| Pulse {
        cell: first + i,
        position_cells: (first + i) as f64 + d,
        amplitude: a,
    };
    Some((pulse(i1, d1, a1), pulse(i2, d2, a2)))
}

/// The vertex offset of the quadratic through a 3 x 3 neighbourhood `q[1 + d1][1 + d2]` of
/// a maximum: gradient `g = ((q+0 - q-0) / 2, (q0+ - q0-) / 2)`, Hessian `H` from the second
/// differences (the cross term from the corners), `d = -H^-1 g`, each clipped to [-0.5, 0.5];
/// where `H` is not negative definite, the two one-dimensional parabolas (0 where not finite).
fn vertex_2d(lo: [f64; 3], mid: [f64; 3], hi: [f64; 3]) -> (f64, f64) {
    let q0 = mid[1];
    let (g1, g2) = (0.5 * (hi[1] - lo[1]), 0.5 * (mid[2] - mid[0]));
    let (h11, h22) = (hi[1] - 2.0 * q0 + lo[1], mid[2] - 2.0 * q0 + mid[0]);
    let h12 = 0.25 * (hi[2] - hi[0] - lo[2] + lo[0]);
    let det = h11 * h22 - h12 * h12;
    if h11 < 0.0 && det > 0.0 {
        // d = -H^-1 g, H^-1 = [h22, -h12; -h12, h11] / det
        let d1 = -(h22 * g1 - h12 * g2) / det;
        let d2 = -(h11 * g2 - h12 * g1) / det;
        if d1.is_finite() && d2.is_finite() {
            return (d1.clamp(-0.5, 0.5), d2.clamp(-0.5, 0.5));
        }
    }
    // (a neighbour with no fit, -inf, gives no offset)
    let finite = |d: f64| if d.is_finite() { d } else { 0.0 };
    (
        finite(parabolic_offset(lo[1], q0, hi[1])),
        finite(parabolic_offset(mid[0], q0, mid[2])),
    )
}

/// The per-channel pulse width and the scratch of the resolution.
#[derive(Debug, Clone)]
pub struct MergedEchoes {
    /// Per slot: the LOS's leading half-width at half maximum, bins (EMA; NaN: none yet).
    hwhm_bins: Vec<f64>,
    /// Per slot: the tracked echo's own width at half maximum, cells, the mean over its first
    /// [`TRACK_WIDTH_HITS`] hits (NaN: none since the track started), and their count. An
    /// extended target (a plate with its own multipath) is wider than the LOS, and not two
    /// echoes.
    track_width_cells: Vec<f64>,
    track_width_hits: Vec<u32>,
    fit: FitScratch,
    resolved: Detections,
    /// Per detection of the capture (after [`Self::resolve`]), whether it stays out of the
    /// range term: a peak wider than one pulse that was not resolved (its position is biased
    /// toward the other echo), or the fitted pulse farther from the track.
    merged: Vec<bool>,
}

impl MergedEchoes {
    pub fn new(n_slots: usize) -> Self {
        Self {
            hwhm_bins: vec![f64::NAN; n_slots],
            track_width_cells: vec![f64::NAN; n_slots],
            track_width_hits: vec![0; n_slots],
            fit: FitScratch::default(),
            resolved: Detections::default(),
            merged: Vec::new(),
        }
    }

    /// Whether detection `i` of this capture stays out of the range term (a wide peak left
    /// whole, or the other echo of a split pair).
    pub fn is_merged(&self, i: usize) -> bool {
        self.merged.get(i).copied().unwrap_or(false)
    }

    /// A new track: its echo's width is learnt again.
    pub fn forget_track(&mut self) {
        self.track_width_cells.fill(f64::NAN);
        self.track_width_hits.fill(0);
    }

    /// The learned half-width at half maximum of slot `slot`, bins (NaN: none yet).
    pub fn hwhm_bins(&self, slot: usize) -> f64 {
        self.hwhm_bins[slot]
    }

    /// Learns the pulse width from this capture's LOS (cell `los_cell`, refined position
    /// `los_pos` bins) on the unsmoothed magnitude: `hwhm <- ema(hwhm, leading half-width)`,
    /// weight `1 - exp(-dt / WIDTH_TAU_S)` with `interval_s` the channel's mean interval
    /// between captures ([`super::clock`]).
    pub fn learn_width(
        &mut self,
        slot: usize,
        magnitude: &[f64],
        (los_cell, los_pos): (usize, f64),
        f: usize,
        interval_s: f64,
    ) {
        let max_cells = (MAX_SIGMA_CELLS * HWHM_PER_SIGMA).ceil() as usize;
        let hw =
            leading_half_width_cells(magnitude, los_cell, los_pos * f as f64, max_cells) / f as f64;
        if hw.is_finite() && hw > 0.0 {
            let alpha = ema_weight(interval_s, WIDTH_TAU_S);
            self.hwhm_bins[slot] = ema_step(self.hwhm_bins[slot], hw, alpha);
        }
    }

    /// With a running track (`track = (lo, hi, predicted)`), replaces each detection in its
    /// gate's cells `[lo, hi]` (where the range term looks), at `pos >= min_pos` (bins) and
    /// with the fit's window clear of the LOS's main lobe (from `los_cell`), that is wider than
    /// [`WIDE_PEAK_RATIO`] single pulses (or than the tracked echo's own width, the mean over
    /// its first hits) by the two pulses of [`two_pulse_fit`], if each would pass the CFAR
    /// test on its own (`|a| > threshold n` at its cell) and the weaker has
    /// [`MIN_AMPLITUDE_RATIO`] of the stronger's amplitude; a pulse within the minimum
    /// separation of another detection is that detection and is dropped (both: the
    /// peak is kept). Marked ([`Self::is_merged`]): a wide peak left whole, and of a split
    /// pair the pulse farther from the track's `predicted` cell. The detections stay in
    /// increasing cell order.
    pub fn resolve(
        &mut self,
        slot: usize,
        cfar: &mut CfarWorkspace,
        u: &[Complex64],
        (f, los_cell, min_pos, threshold): (usize, usize, f64, f64),
        track: Option<(usize, usize, f64)>,
    ) {
        self.merged.clear();
        // (without a running track nothing: the acquisition's window keeps the plain peaks)
        let Some((lo, hi, predicted)) = track else {
            return;
        };
        let sigma_cells = self.hwhm_bins[slot] * f as f64 / HWHM_PER_SIGMA;
        if !(MIN_SIGMA_CELLS..=MAX_SIGMA_CELLS).contains(&sigma_cells) {
            return;
        }
        // the two-pulse model has no LOS term: its window must clear the LOS's main lobe
        let half = (TEMPLATE_SIGMAS * sigma_cells).ceil() as usize;
        let search = (SEARCH_SIGMAS * sigma_cells).ceil() as usize;
        let first_cell = los_cell + search + 1 + 2 * half;
        // wider than WIDE_PEAK_RATIO single pulses, or than the tracked echo has been
        let pulse_cells = 2.0 * HWHM_PER_SIGMA * sigma_cells;
        let own = self.track_width_cells[slot];
        let wide_cells = WIDE_PEAK_RATIO * if own > pulse_cells { own } else { pulse_cells };
        let max_cells = wide_cells.ceil() as usize;
        let min_sep_cells = MIN_SEPARATION_SIGMAS * sigma_cells;
        let det = &cfar.detections;
        let a = cfar.amplitude();
        // the tracked echo (the candidate nearest the prediction in the gate) teaches its width
        let nearest = (0..det.len())
            .filter(|&i| (lo..=hi).contains(&det.index[i]))
            .min_by(|&i, &j| {
                let (di, dj) = (
                    det.index[i] as f64 - predicted,
                    det.index[j] as f64 - predicted,
                );
                di.abs().total_cmp(&dj.abs())
            });
        let hits = &mut self.track_width_hits[slot];
        if let Some(i) = nearest.filter(|_| *hits < TRACK_WIDTH_HITS) {
            // mean <- mean + (w - mean) / n over the finite widths (the first: w)
            let w = full_width_cells(a, det.index[i], 4 * max_cells);
            if w.is_finite() {
                *hits += 1;
                let mean = if own.is_nan() { w } else { own };
                self.track_width_cells[slot] = mean + (w - mean) / *hits as f64;
            }
        }
        // the common capture: no peak is wide, nothing is copied
        let wide = |i: usize| {
            det.position_bins[i] >= min_pos
                && det.index[i] >= first_cell
                && (lo..=hi).contains(&det.index[i])
                && full_width_cells(a, det.index[i], max_cells) > wide_cells
        };
        if !(0..det.len()).any(wide) {
            return;
        }
        let out = &mut self.resolved;
        clear(out);
        let noise = cfar.noise();
        let merged = &mut self.merged;
        for i in 0..det.len() {
            let is_wide = wide(i);
            let split = if is_wide {
                two_pulse_fit(u, det.index[i], sigma_cells, &mut self.fit)
            } else {
                None
            };
            let Some((p1, p2)) = split else {
                copy_detection(det, i, out);
                merged.push(is_wide);
                continue;
            };
            // a pulse on another detection is that detection (its flank was fitted)
            let free = |p: &Pulse| {
                (0..det.len()).all(|j| {
                    j == i || (det.index[j] as f64 - p.position_cells).abs() >= min_sep_cells
                })
            };
            // each a detection on its own: |a| > threshold n, and >= MIN_AMPLITUDE_RATIO of
            // the other
            let (m1, m2) = (p1.amplitude.norm(), p2.amplitude.norm());
            let passes = |p: &Pulse, a: f64| a > threshold * noise[p.cell];
            let balanced = m1.min(m2) >= MIN_AMPLITUDE_RATIO * m1.max(m2);
            let (k1, k2) = (free(&p1), free(&p2));
            if !(balanced && passes(&p1, m1) && passes(&p2, m2) && (k1 || k2)) {
                copy_detection(det, i, out);
                merged.push(true);
                continue;
            }
            // with a track, the pulse farther from its prediction is the other echo: out of
            // the range term (at most one of two echoes is the tracked one)
            let far = |p: &Pulse, q: &Pulse| {
                (p.position_cells - predicted).abs() > (q.position_cells - predicted).abs()
            };
            for (p, keep, other) in [(p1, k1, p2), (p2, k2, p1)] {
                if keep {
                    push_pulse(&p, noise[p.cell], f, out);
                    merged.push(far(&p, &other));
                }
            }
        }
        std::mem::swap(&mut cfar.detections, &mut self.resolved);
    }
}

fn clear(d: &mut Detections) {
    d.index.clear();
    d.position_bins.clear();
    d.value.clear();
    d.amplitude.clear();
    d.noise.clear();
    d.snr_db.clear();
}

fn copy_detection(from: &Detections, i: usize, to: &mut Detections) {
    to.index.push(from.index[i]);
    to.position_bins.push(from.position_bins[i]);
    to.value.push(from.value[i]);
    to.amplitude.push(from.amplitude[i]);
    to.noise.push(from.noise[i]);
    to.snr_db.push(from.snr_db[i]);
}

/// A fitted pulse as a detection: position `x / f`, its complex amplitude as the value,
/// `SNR = 20 log10(|a| / n)`.
fn push_pulse(p: &Pulse, noise: f64, f: usize, to: &mut Detections) {
    let a = p.amplitude.norm();
    to.index.push(p.cell);
    to.position_bins.push(p.position_cells / f as f64);
    to.value.push(p.amplitude);
    to.amplitude.push(a);
    to.noise.push(noise);
    to.snr_db.push(20.0 * (a / noise).log10());
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sum_k amp_k exp(-((x - t_k) / sigma)^2 / 2)` on cells `x = 0..n`.
    fn pulses(n: usize, sigma: f64, echoes: &[(f64, Complex64)]) -> Vec<Complex64> {
        (0..n)
            .map(|x| {
                echoes
                    .iter()
                    .fold(Complex64::new(0.0, 0.0), |acc, &(t, a)| {
                        let z = (x as f64 - t) / sigma;
                        acc + a * (-0.5 * z * z).exp()
                    })
            })
            .collect()
    }

    #[test]
    fn two_pulses_one_and_a_half_widths_apart_are_resolved_without_bias() {
        // sigma 3.7 cells (a 2.2-bin FWHM at 4 cells per bin); the stronger echo 1.5 bins
        // (6 cells) in front of the target, at several relative phases
        let sigma = 3.7;
        let mut s = FitScratch::default();
        for k in 0..8 {
            let ph = k as f64 * std::f64::consts::PI / 4.0 + 0.3;
            let target = 60.3;
            let u = pulses(
                120,
                sigma,
                &[
                    (target, Complex64::new(1.0, 0.0)),
                    (target - 6.0, Complex64::from_polar(1.3, ph)),
                ],
            );
            let a: Vec<f64> = u.iter().map(|z| z.norm()).collect();
            let c = (1..119).fold(1, |b, i| if a[i] > a[b] { i } else { b });
            let (p1, p2) = two_pulse_fit(&u, c, sigma, &mut s).expect("a split");
            // the target's position within 0.3 cell (1.1 cm of distance; worst near
            // antiphase), its amplitude (read at the grid cell)
            assert!((p2.position_cells - target).abs() < 0.3, "{ph}: {p2:?}");
            // (the stronger echo near antiphase within a cell: the grid pair is wider there)
            assert!(
                (p1.position_cells - (target - 6.0)).abs() < 1.0,
                "{ph}: {p1:?}"
            );
            assert!(
                (p2.amplitude - Complex64::new(1.0, 0.0)).norm() < 0.25,
                "{p2:?}"
            );
            // the parabola through the merged peak is off by a cell or more where the
            // echoes add (the bias the fit removes)
            if (ph % (2.0 * std::f64::consts::PI)) < 1.0 {
                let pos = c as f64 + parabolic_offset(a[c - 1], a[c], a[c + 1]);
                assert!((pos - target).abs() > 1.0, "{ph}: {pos}");
            }
        }
    }

    #[test]
    fn a_single_pulse_is_not_split_and_widths_are_measured() {
        let sigma = 3.7;
        let u = pulses(80, sigma, &[(40.4, Complex64::new(0.0, 2.0))]);
        let a: Vec<f64> = u.iter().map(|z| z.norm()).collect();
        // FWHM = 2 sqrt(2 ln 2) sigma, to the linear interpolation's error
        let fwhm = 2.0 * HWHM_PER_SIGMA * sigma;
        assert!((full_width_cells(&a, 40, 20) - fwhm).abs() < 0.05);
        let hw = leading_half_width_cells(&a, 40, 40.4, 20);
        assert!((hw - fwhm / 2.0).abs() < 0.05, "{hw}");
        // a peak on a flank that never halves, or no room: infinite / NaN
        assert!(full_width_cells(&a, 40, 3).is_infinite());
        assert!(leading_half_width_cells(&a, 40, 40.4, 3).is_nan());
        // no split is better than the pulse itself (None, or a negligible second pulse)
        let mut s = FitScratch::default();
        if let Some((p1, p2)) = two_pulse_fit(&u, 40, sigma, &mut s) {
            let (a1, a2) = (p1.amplitude.norm(), p2.amplitude.norm());
            assert!(
                a1.min(a2) < MIN_AMPLITUDE_RATIO * a1.max(a2),
                "{p1:?} {p2:?}"
            );
        }
        // out of bounds or too narrow a template: none
        assert!(two_pulse_fit(&u, 5, sigma, &mut s).is_none());
        assert!(two_pulse_fit(&u, 40, 0.5, &mut s).is_none());
    }
}
