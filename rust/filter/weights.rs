//! Log-weight normalisation by log-sum-exp and the effective sample size.

use crate::isa::{Isa, Kernel};
use crate::{check_len, CoreError, CoreResult};

pub use crate::math::{exp_non_positive, EXP_CUTOFF};

/// Weights below this are left out of sums of squares (their squares would be subnormal);
/// the effect on ESS or variance is below 1e-150 relative.
pub(crate) const TINY_WEIGHT: f64 = 1e-150;

/// Independent accumulators of the vectorised sums (four AVX-512 vectors: enough independent
/// chains to hide the latency of the adds, and too many for the compiler to turn them into
/// in-order scalar reductions); the summation order is fixed, so results are the same on
/// every instruction set. A power of two.
pub(crate) const LANES: usize = 32;
const _: () = assert!(LANES.is_power_of_two(), "reduce halves the lanes");

/// Pairwise sum of the lane accumulators: `acc[k] = acc[2k] + acc[2k+1]` until one is left.
#[inline(always)]
fn reduce(mut acc: [f64; LANES]) -> f64 {
    let mut width = LANES;
    while width > 1 {
        width /= 2;
        for k in 0..width {
            acc[k] = acc[2 * k] + acc[2 * k + 1];
        }
    }
    acc[0]
}

/// `sum_i f(x_i, y_i)` over the common length: [`LANES`] partial sums over the full blocks
/// (`acc[k]` adds the elements `k, k + LANES, k + 2 LANES, ..` in that order), reduced
/// pairwise, then the remainder in order. On the baseline path the accumulators are swept
/// [`SWEEP`] at a time over all the blocks ([`sum_pairs_swept`]), the same bits.
#[inline(always)]
pub(crate) fn sum_pairs(isa: Isa, x: &[f64], y: &[f64], f: impl Fn(f64, f64) -> f64) -> f64 {
    if isa == Isa::Baseline {
        return sum_pairs_swept(x, y, f);
    }
    let n = x.len().min(y.len());
    let (cx, cy) = (x[..n].chunks_exact(LANES), y[..n].chunks_exact(LANES));
    let (rx, ry) = (cx.remainder(), cy.remainder());
    let mut acc = [0.0; LANES];
    for (a, b) in cx.zip(cy) {
        for k in 0..LANES {
            acc[k] += f(a[k], b[k]);
        }
    }
    let mut total = reduce(acc);
    for (a, b) in rx.iter().zip(ry) {
        total += f(*a, *b);
    }
    total
}

/// Accumulators of one sweep of [`sum_pairs_swept`] (four SSE2/NEON vectors).
const SWEEP: usize = 8;
const _: () = assert!(LANES % SWEEP == 0, "sweeps tile the lanes");

/// [`sum_pairs`] with the [`LANES`] accumulators computed [`SWEEP`] at a time, each sweep over
/// all the blocks: every accumulator adds its own elements in block order, so the bits are
/// those of the one-sweep loop. For SSE2: all [`LANES`] at once fill its sixteen registers,
/// and the compiler kept them on the stack (a load and a store per vector); the wider paths
/// have the registers, and sweeping would only add loop overhead there. (On aarch64, whose
/// baseline NEON has 32 registers, this could not be measured here.)
#[inline(always)]
fn sum_pairs_swept(x: &[f64], y: &[f64], f: impl Fn(f64, f64) -> f64) -> f64 {
    let n = x.len().min(y.len());
    let full = n - n % LANES;
    let (bx, by) = (&x[..full], &y[..full]);
    let mut acc = [0.0; LANES];
    for (s, out) in acc.chunks_exact_mut(SWEEP).enumerate() {
        let lanes = s * SWEEP..(s + 1) * SWEEP;
        let mut a = [0.0; SWEEP];
        for (cx, cy) in bx.chunks_exact(LANES).zip(by.chunks_exact(LANES)) {
            let (cx, cy) = (&cx[lanes.clone()], &cy[lanes.clone()]);
            for k in 0..SWEEP {
                a[k] += f(cx[k], cy[k]);
            }
        }
        out.copy_from_slice(&a);
    }
    let mut total = reduce(acc);
    for (a, b) in x[full..n].iter().zip(&y[full..n]) {
        total += f(*a, *b);
    }
    total
}

/// `sum_i f(x_i, y_i)` where `f` may also update both elements in place: the lanes and the
/// order of [`sum_pairs`] (so the same bits as an update pass followed by a `sum_pairs`
/// pass over the updated values), in one pass.
#[inline(always)]
pub(crate) fn update_and_sum(
    x: &mut [f64],
    y: &mut [f64],
    f: impl Fn(&mut f64, &mut f64) -> f64,
) -> f64 {
    let n = x.len().min(y.len());
    let (x, y) = (&mut x[..n], &mut y[..n]);
    let (mut cx, mut cy) = (x.chunks_exact_mut(LANES), y.chunks_exact_mut(LANES));
    let mut acc = [0.0; LANES];
    for (a, b) in (&mut cx).zip(&mut cy) {
        for k in 0..LANES {
            acc[k] += f(&mut a[k], &mut b[k]);
        }
    }
    let mut total = reduce(acc);
    for (a, b) in cx.into_remainder().iter_mut().zip(cy.into_remainder()) {
        total += f(a, b);
    }
    total
}

/// `sum x_i y_i` (see [`sum_pairs`]).
#[inline(always)]
pub(crate) fn dot_lanes(isa: Isa, x: &[f64], y: &[f64]) -> f64 {
    sum_pairs(isa, x, y, |a, b| a * b)
}

/// Maximum of a slice, NaN ignored (-inf if empty or all NaN); four independent chains.
pub(crate) fn max_ignoring_nan(x: &[f64]) -> f64 {
    let mut m = [f64::NEG_INFINITY; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            m[k] = if c[k] > m[k] { c[k] } else { m[k] };
        }
    }
    for &v in rest {
        m[0] = if v > m[0] { v } else { m[0] };
    }
    m.iter()
        .copied()
        .fold(f64::NEG_INFINITY, |a, b| if b > a { b } else { a })
}

/// Normalises log weights given their maximum, in place, and writes the linear weights:
/// `w_i = exp(lw_i - max) / sum_j exp(lw_j - max)`, `lw_i <- lw_i - max - log(sum)`, on the
/// instruction-set path `isa`. Returns `ESS = 1 / sum(w^2)` clipped to [1, N]. Error if the
/// weights are degenerate (NaN, +inf, or all -inf).
pub(crate) fn normalize_with_max(
    isa: Isa,
    log_w: &mut [f64],
    w: &mut [f64],
    max: f64,
) -> CoreResult<f64> {
    isa.run(Normalize { isa, log_w, w, max })
}

/// Operands of one [`normalize_with_max`].
struct Normalize<'a> {
    isa: Isa,
    log_w: &'a mut [f64],
    w: &'a mut [f64],
    max: f64,
}

impl Kernel for Normalize<'_> {
    type Output = CoreResult<f64>;
    #[inline(always)]
    fn run(self) -> CoreResult<f64> {
        normalize_body(self.isa, self.log_w, self.w, self.max)
    }
}

#[inline(always)]
fn normalize_body(isa: Isa, log_w: &mut [f64], w: &mut [f64], max: f64) -> CoreResult<f64> {
    let n = log_w.len().min(w.len());
    let (log_w, w) = (&mut log_w[..n], &mut w[..n]);
    // e_i = exp(lw_i - max) in [0, 1], then their sum: two passes, so that the exponential's
    // loop has the registers for its constants (with the 32 accumulators beside it, SSE2's
    // sixteen registers spilled and shuffled them every vector); the sum's bits are the same.
    // On the baseline, eight at a time (four SSE2 vectors' polynomials side by side: one
    // vector's chain of dependent multiply-adds left the two-lane path waiting, 3-4 % of the
    // update measured by examples/kernel_times.rs)
    if isa == Isa::Baseline {
        exp_lanes_into(w, log_w, max);
    } else {
        for (wi, lw) in w.iter_mut().zip(log_w.iter()) {
            *wi = exp_non_positive(*lw - max);
        }
    }
    let sum = sum_pairs(isa, w, w, |wi, _| wi);
    // the maximum contributes exp(0) = 1; anything else is NaN / inf / all -inf
    if !(sum >= 1.0 && sum.is_finite()) {
        return Err(CoreError::InvalidState(format!(
            "log weights are degenerate (max {max}, sum of exp {sum}): expected finite log \
             weights with at least one > -inf"
        )));
    }
    // log-sum-exp = max + log(sum)
    let lse = max + sum.ln();
    let inv = 1.0 / sum;
    // w_i = e_i / sum, log w_i = lw_i - lse, and in the same pass ESS = 1 / sum(w^2)
    // (squares of weights < 1e-150 would be subnormal: left out)
    let sum_sq = update_and_sum(w, log_w, |wi, lw| {
        *wi *= inv;
        *lw -= lse;
        let x = if *wi > TINY_WEIGHT { *wi } else { 0.0 };
        x * x
    });
    Ok((1.0 / sum_sq).clamp(1.0, n as f64))
}

/// Lanes of [`exp_lanes_into`]: four SSE2 vectors.
const EXP_LANES: usize = 8;

/// `w_i = exp(lw_i - max)` [`EXP_LANES`] at a time ([`exp_non_positive_lanes`]), the rest one
/// by one: the bits of the one-by-one loop.
#[inline(always)]
fn exp_lanes_into(w: &mut [f64], log_w: &[f64], max: f64) {
    let (mut wc, mut lc) = (w.chunks_exact_mut(EXP_LANES), log_w.chunks_exact(EXP_LANES));
    for (wo, li) in (&mut wc).zip(&mut lc) {
        let x: [f64; EXP_LANES] = std::array::from_fn(|k| li[k] - max);
        wo.copy_from_slice(&crate::math::exp_non_positive_lanes(x));
    }
    for (wi, lw) in wc.into_remainder().iter_mut().zip(lc.remainder()) {
        *wi = exp_non_positive(*lw - max);
    }
}

/// Normalises `log_w` in place (to normalised log weights) and writes `w`; returns the ESS.
/// Runs on the process's instruction-set path ([`Isa::selected`]).
pub fn normalize_log_weights(log_w: &mut [f64], w: &mut [f64]) -> CoreResult<f64> {
    if log_w.is_empty() {
        return Err(CoreError::invalid("log_w", "at least 1 weight", 0));
    }
    check_len("w", log_w.len(), w.len())?;
    if let Some(i) = log_w.iter().position(|x| x.is_nan() || *x == f64::INFINITY) {
        return Err(CoreError::invalid(
            "log_w",
            "log weights that are not NaN or +inf",
            format!("{} at index {i}", log_w[i]),
        ));
    }
    let max = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return Err(CoreError::invalid(
            "log_w",
            "at least one log weight > -inf",
            "all -inf",
        ));
    }
    normalize_with_max(Isa::selected()?, log_w, w, max)
}

/// `(w, ESS)` of log weights (allocating wrapper).
pub fn normalize(log_w: &[f64]) -> CoreResult<(Vec<f64>, f64)> {
    let mut lw = log_w.to_vec();
    let mut w = vec![0.0; lw.len()];
    let ess = normalize_log_weights(&mut lw, &mut w)?;
    Ok((w, ess))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweeps_give_the_bits_of_one_pass() {
        for n in [0, 1, 7, 31, 32, 33, 64, 100, 1000, 1023] {
            let x: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.731).sin() * 1e3).collect();
            let y: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.173).cos() + 1e-9).collect();
            let f = |a: f64, b: f64| a * b + a / (1.0 + b * b);
            // (a path other than the baseline selects the one-sweep loop; here it runs
            // compiled for the test's own target)
            let expect = sum_pairs(Isa::Avx512, &x, &y, f);
            assert_eq!(
                sum_pairs_swept(&x, &y, f).to_bits(),
                expect.to_bits(),
                "n {n}"
            );
            assert_eq!(
                sum_pairs(Isa::Baseline, &x, &y, f).to_bits(),
                expect.to_bits()
            );
        }
    }

    #[test]
    fn one_very_unlikely_particle_gives_no_nan() {
        let (w, ess) = normalize(&[-1e6, 0.0, 0.0, -1.0]).unwrap();
        assert!(w.iter().all(|x| x.is_finite()));
        assert_eq!(w[0], 0.0);
        let e = (-1.0f64).exp();
        assert!((w[1] - 1.0 / (2.0 + e)).abs() < 1e-15);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert!((1.0..=4.0).contains(&ess));
        // every log weight hugely negative (one wrong peak 3 m away): still a distribution
        let (w, _) = normalize(&[-1e6, -1e6 - 1.0]).unwrap();
        assert!((w[0] - 1.0 / (1.0 + (-1.0f64).exp())).abs() < 1e-12);
    }

    #[test]
    fn ess_is_between_one_and_n() {
        let (_, ess) = normalize(&[0.0; 10]).unwrap();
        assert!((ess - 10.0).abs() < 1e-12);
        let (_, ess) = normalize(&[0.0, -1e3, -1e3]).unwrap();
        assert_eq!(ess, 1.0);
        let lw: Vec<f64> = (0..100)
            .map(|i| -((i as f64) * 0.37).sin().abs() * 5.0)
            .collect();
        let (w, ess) = normalize(&lw).unwrap();
        assert!((1.0..=100.0).contains(&ess));
        let direct = 1.0 / w.iter().map(|x| x * x).sum::<f64>();
        assert!((ess - direct).abs() < 1e-12 * direct);
    }

    #[test]
    fn degenerate_weights_are_errors() {
        assert!(normalize(&[]).is_err());
        assert!(normalize(&[f64::NAN, 0.0]).is_err());
        assert!(normalize(&[f64::INFINITY, 0.0]).is_err());
        assert!(normalize(&[f64::NEG_INFINITY; 3]).is_err());
        let (w, _) = normalize(&[f64::NEG_INFINITY, 0.0]).unwrap();
        assert_eq!(w, vec![0.0, 1.0]);
    }
}
