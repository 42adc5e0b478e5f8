//! Stage A's per-capture choices: which CFAR candidates qualify as targets, the K strongest
//! of them (the range term), the stage-A target and its fallback when nothing qualifies.

use crate::cfar::{CfarWorkspace, Detections};
use crate::filter::likelihood::MAX_RANGE_CANDIDATES;
use crate::geometry::Geometry;
use crate::peak::{clip_cell, round_to_i64};
use crate::reliability::confidence_scalar;
use crate::{Complex64, SPEED_OF_LIGHT_AIR_MPS};

/// Converts excess delays (bins after the LOS) into coarse distances.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RangeScale {
    pub geometry: Geometry,
    pub sample_period_s: f64,
    /// The capture's channel's calibrated offset, m.
    pub offset_m: f64,
}

impl RangeScale {
    /// `L = |tx - rx| + c_air excess Ts`, then the distance `d(L) - offset`.
    #[inline]
    pub fn coarse_distance_m(&self, excess_bins: f64) -> f64 {
        let path_m = self.geometry.direct_path_m()
            + SPEED_OF_LIGHT_AIR_MPS * excess_bins * self.sample_period_s;
        self.geometry.distance_m(path_m) - self.offset_m
    }

    /// The inverse for a channel offset `offset_m`: `excess = (L(d + offset) - |tx - rx|) /
    /// (c_air Ts)`, the plane kept at least `d_min_m` from the antennas.
    #[inline]
    pub fn excess_bins(&self, d_m: f64, offset_m: f64, d_min_m: f64) -> f64 {
        let path_m = self.geometry.path_m((d_m + offset_m).max(d_min_m));
        (path_m - self.geometry.direct_path_m()) / (SPEED_OF_LIGHT_AIR_MPS * self.sample_period_s)
    }
}

/// A target peak of one capture (NaN fields: none).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Target {
    pub pos: f64,
    pub value: Complex64,
    pub snr_db: f64,
    pub coarse_m: f64,
}

impl Target {
    pub const NONE: Target = Target {
        pos: f64::NAN,
        value: Complex64::new(f64::NAN, f64::NAN),
        snr_db: f64::NAN,
        coarse_m: f64::NAN,
    };

    /// Detection `i` with its coarse distance.
    pub fn of_detection(det: &Detections, i: usize, coarse_m: f64) -> Self {
        Target {
            pos: det.position_bins[i],
            value: det.value[i],
            snr_db: det.snr_db[i],
            coarse_m,
        }
    }
}

/// The qualifying candidates of one capture and the range candidates drawn from them; the
/// buffers are kept between captures (no allocation once grown).
#[derive(Debug, Clone)]
pub(crate) struct Candidates {
    /// Qualifying CFAR candidates: (detection index, coarse distance m).
    pub qualifying: Vec<(usize, f64)>,
    /// Ranked candidates: detection index, coarse distance, weight, SNR (first `n`); the
    /// range term takes the first `k_range` of them.
    idx: [usize; MAX_RANGE_CANDIDATES],
    z_m: [f64; MAX_RANGE_CANDIDATES],
    w: [f64; MAX_RANGE_CANDIDATES],
    snr_db: [f64; MAX_RANGE_CANDIDATES],
    excess_bins: [f64; MAX_RANGE_CANDIDATES],
    n: usize,
    k_range: usize,
    /// The one range candidate is the fallback target (no detection).
    fallback: bool,
}

impl Candidates {
    pub fn new() -> Self {
        Self {
            qualifying: Vec::with_capacity(64),
            idx: [0; MAX_RANGE_CANDIDATES],
            z_m: [f64::NAN; MAX_RANGE_CANDIDATES],
            w: [0.0; MAX_RANGE_CANDIDATES],
            snr_db: [f64::NAN; MAX_RANGE_CANDIDATES],
            excess_bins: [f64::NAN; MAX_RANGE_CANDIDATES],
            n: 0,
            k_range: 1,
            fallback: false,
        }
    }

    /// Qualifying candidates: at `pos >= los_pos + exclusion_bins` and `d <= max_distance_m`
    /// (NaN: no limit).
    pub fn qualify(
        &mut self,
        det: &Detections,
        los_pos: f64,
        exclusion_bins: f64,
        max_distance_m: f64,
        scale: &RangeScale,
    ) {
        let min_pos = los_pos + exclusion_bins;
        self.qualifying.clear();
        for i in 0..det.len() {
            let pos = det.position_bins[i];
            if pos < min_pos {
                continue;
            }
            let d = scale.coarse_distance_m(pos - los_pos);
            if d > max_distance_m {
                continue; // false for NaN (no limit)
            }
            self.qualifying.push((i, d));
        }
    }

    /// Ranked candidates: the `k_max >= k_range >= 1` highest-SNR qualifying candidates, in
    /// decreasing SNR (ties: earlier first); the range term takes the first `k_range`.
    pub fn rank(&mut self, det: &Detections, k_max: usize, k_range: usize) {
        self.k_range = k_range.min(k_max);
        let mut n = 0usize;
        for &(i, d) in &self.qualifying {
            let snr = det.snr_db[i];
            // insertion position: after every kept candidate with SNR >= this one
            let mut j = n;
            while j > 0 && det.snr_db[self.idx[j - 1]] < snr {
                j -= 1;
            }
            if j >= k_max {
                continue;
            }
            for m in (j..n.min(k_max - 1)).rev() {
                self.idx[m + 1] = self.idx[m];
                self.z_m[m + 1] = self.z_m[m];
            }
            self.idx[j] = i;
            self.z_m[j] = d;
            n = (n + 1).min(k_max);
        }
        self.n = n;
    }

    /// The highest-SNR qualifying candidate: (detection index, coarse distance).
    pub fn best(&self) -> Option<(usize, f64)> {
        (self.n > 0).then(|| (self.idx[0], self.z_m[0]))
    }

    /// Weights `c_k = 1 / (1 + exp(-slope (snr_k - midpoint)))`; with no candidate, the
    /// fallback coarse distance (if finite) becomes the one range candidate with weight 1
    /// (it is no detection: [`ranked`](Self::ranked) stays empty).
    pub fn weigh(
        &mut self,
        det: &Detections,
        los_pos: f64,
        slope: f64,
        midpoint: f64,
        fallback_m: f64,
    ) {
        for j in 0..self.n {
            self.snr_db[j] = det.snr_db[self.idx[j]];
            self.excess_bins[j] = det.position_bins[self.idx[j]] - los_pos;
            self.w[j] = confidence_scalar(self.snr_db[j], slope, midpoint);
        }
        self.fallback = self.n == 0 && fallback_m.is_finite();
        if self.fallback {
            self.z_m[0] = fallback_m;
            self.w[0] = 1.0;
        }
    }

    fn n_range(&self) -> usize {
        if self.fallback {
            1
        } else {
            self.n.min(self.k_range)
        }
    }

    /// Range candidates' distances, m.
    pub fn ranges_m(&self) -> &[f64] {
        &self.z_m[..self.n_range()]
    }

    /// Range candidates' detection indices (the fallback: none).
    pub fn range_detections(&self) -> &[usize] {
        if self.fallback {
            &[]
        } else {
            &self.idx[..self.n_range()]
        }
    }

    /// Range candidates' weights.
    pub fn weights(&self) -> &[f64] {
        &self.w[..self.n_range()]
    }

    /// Every ranked detection: distances (m), weights, SNRs (dB) and excess delays (bins).
    pub fn ranked(&self) -> (&[f64], &[f64], &[f64], &[f64]) {
        let n = if self.fallback { 0 } else { self.n };
        (
            &self.z_m[..n],
            &self.w[..n],
            &self.snr_db[..n],
            &self.excess_bins[..n],
        )
    }

    /// The distances of the ranked detections other than detection `i`, m.
    pub fn ranked_other_than(&self, i: usize) -> impl Iterator<Item = f64> + '_ {
        let n = if self.fallback { 0 } else { self.n };
        self.idx[..n]
            .iter()
            .zip(&self.z_m[..n])
            .filter(move |(&j, _)| j != i)
            .map(|(_, &d)| d)
    }

    /// The SNR of the highest-SNR ranked detection farther than `gate_m` from `to_m` (NaN:
    /// none): a running track's rival.
    pub fn strongest_outside(&self, to_m: f64, gate_m: f64) -> f64 {
        self.strongest_between(to_m, gate_m, f64::INFINITY)
    }

    /// The SNR of the strongest ranked candidate outside `to_m +- gate_m` but within
    /// `to_m +- near_m`, dB (NaN: none).
    pub fn strongest_between(&self, to_m: f64, gate_m: f64, near_m: f64) -> f64 {
        let (z, _, snr, _) = self.ranked();
        z.iter()
            .zip(snr)
            .find(|(&d, _)| {
                let e = (d - to_m).abs();
                e > gate_m && e <= near_m
            })
            .map_or(f64::NAN, |(_, &s)| s)
    }

    /// The qualifying candidate nearest `to_m` (first on ties): (detection index, coarse
    /// distance m); the association of the phase target and of the track's health.
    pub fn nearest(&self, to_m: f64) -> Option<(usize, f64)> {
        let mut nearest: Option<(usize, f64, f64)> = None;
        for &(i, d) in &self.qualifying {
            let e = (d - to_m).abs();
            if nearest.is_none_or(|(_, _, b)| e < b) {
                nearest = Some((i, d, e));
            }
        }
        nearest.map(|(i, d, _)| (i, d))
    }
}

/// With no qualifying candidate: the peak at the channel's previous excess delay
/// (`prev_excess` NaN: none), read off the grid at `cell = round((los_pos + excess) f)`.
pub(crate) fn fallback_target(
    prev_excess_bins: f64,
    los_pos: f64,
    factor: usize,
    cfar: &CfarWorkspace,
    upsampled: &[Complex64],
    scale: &RangeScale,
) -> Target {
    if prev_excess_bins.is_nan() {
        return Target::NONE;
    }
    let pos = los_pos + prev_excess_bins;
    let cell = clip_cell(round_to_i64(pos * factor as f64), upsampled.len());
    let (a, noise) = (cfar.amplitude()[cell], cfar.noise()[cell]);
    Target {
        pos,
        value: upsampled[cell],
        // SNR = 20 log10(a / n)
        snr_db: 20.0 * (a / noise).log10(),
        coarse_m: scale.coarse_distance_m(prev_excess_bins),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn detections(pos: &[f64], snr: &[f64]) -> Detections {
        Detections {
            index: (0..pos.len()).collect(),
            position_bins: pos.to_vec(),
            value: vec![Complex64::new(1.0, 0.0); pos.len()],
            amplitude: vec![1.0; pos.len()],
            noise: vec![1.0; pos.len()],
            snr_db: snr.to_vec(),
        }
    }

    fn scale() -> RangeScale {
        RangeScale {
            geometry: Geometry::new([0.186, 0.0, 0.181], [0.0; 3]).unwrap(),
            sample_period_s: 1.0016e-9,
            offset_m: 0.0,
        }
    }

    #[test]
    fn excess_bins_inverts_the_coarse_distance() {
        let mut sc = scale();
        sc.offset_m = 0.03;
        let d_min = sc.geometry.distance_m(sc.geometry.direct_path_m());
        for d in [0.4, 1.0, 2.5, 6.0] {
            let excess = sc.excess_bins(d, sc.offset_m, d_min);
            assert!((sc.coarse_distance_m(excess) - d).abs() < 1e-9, "{d}");
            // the bistatic path grows by about twice the distance: ~2 d / (c Ts) bins
            let far = sc.excess_bins(d + 0.15, sc.offset_m, d_min) - excess;
            assert!((far - 0.3 / (SPEED_OF_LIGHT_AIR_MPS * sc.sample_period_s)).abs() < 0.1);
        }
        // nearer than the antennas: the plane stays there (the LOS itself, excess 0)
        assert!(sc.excess_bins(-1.0, 0.0, d_min).abs() < 1e-12);
    }

    #[test]
    fn qualification_excludes_the_los_region_and_far_candidates() {
        let det = detections(&[10.5, 12.0, 20.0, 45.0], &[20.0, 10.0, 12.0, 30.0]);
        let mut c = Candidates::new();
        c.qualify(&det, 10.0, 1.5, f64::NAN, &scale());
        let kept: Vec<usize> = c.qualifying.iter().map(|q| q.0).collect();
        assert_eq!(kept, [1, 2, 3]);
        let far = c.qualifying[2].1;
        c.qualify(&det, 10.0, 1.5, far - 0.01, &scale());
        assert_eq!(c.qualifying.len(), 2);
    }

    #[test]
    fn ranking_keeps_the_strongest_in_order_with_stable_ties() {
        let det = detections(&[12.0, 14.0, 16.0, 18.0], &[10.0, 30.0, 10.0, 20.0]);
        let mut c = Candidates::new();
        c.qualify(&det, 10.0, 1.5, f64::NAN, &scale());
        c.rank(&det, 3, 3);
        let order: Vec<usize> = c.idx[..c.n].to_vec();
        assert_eq!(order, [1, 3, 0]);
        c.rank(&det, 1, 1);
        assert_eq!(c.best().unwrap().0, 1);
        c.weigh(&det, 10.0, 0.3, 5.0, f64::NAN);
        assert_eq!(c.ranges_m().len(), 1);
        assert!(c.weights()[0] > 0.99);
    }

    #[test]
    fn no_candidate_falls_back_to_the_given_distance() {
        let det = detections(&[], &[]);
        let mut c = Candidates::new();
        c.qualify(&det, 10.0, 1.5, f64::NAN, &scale());
        c.rank(&det, 4, 4);
        assert!(c.best().is_none());
        c.weigh(&det, 10.0, 0.3, 5.0, 2.5);
        assert_eq!((c.ranges_m(), c.weights()), (&[2.5][..], &[1.0][..]));
        assert!(c.ranked().0.is_empty());
        c.rank(&det, 4, 4);
        c.weigh(&det, 10.0, 0.3, 5.0, f64::NAN);
        assert!(c.ranges_m().is_empty());
    }
}
