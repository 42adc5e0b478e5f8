//! Systematic resampling with the uniform passed in (index-for-index comparable with a numpy
//! implementation).

use crate::isa::Isa;
use crate::{check_len, CoreError, CoreResult};

/// Fraction bits `S` of the fixed-point weights for `n` particles: `min(51, 62 - bits(n))`,
/// so a weight below 2 scaled by `2^S` is below `2^52` (rounded exactly by the `2^52` trick)
/// and `n C_i < 2^(bits(n) + S + 2) <= 2^64` for weights summing to less than 4 (normalised
/// weights sum to 1 within rounding). `S >= 30` for `n < 2^32`.
pub fn fixed_point_bits(n: usize) -> u32 {
    let bits = usize::BITS - n.leading_zeros();
    (62 - bits.min(32)).min(51)
}

/// Systematic resampling without argument checks (`w` non-empty, finite, `>= 0`, summing to
/// about 1; `idx.len() == w.len()`, `marks.len() == w.len() + 1`, `w.len() < 2^32`; `marks`
/// is scratch).
///
/// In fixed point with `S = fixed_point_bits(N)` fraction bits, so every sum is exact and the
/// result depends on no summation order: `W_i = round(w_i 2^S)` (ties to even),
/// `C_i = W_0 + .. + W_i` (integers), `U0 = floor(u0 2^S)`. Pointer `j` sits at
/// `j 2^S + U0`; its index is the first `i` with `N C_i > j 2^S + U0`, the last index if
/// rounding leaves the sum short. This is the textbook `(u0 + j) / N < C_i` with the weights
/// rounded to `2^-S` (`< 1e-15` each: a particle that light has no expected copy).
///
/// Branch-free in two passes, O(N), no allocation:
/// 1. `K_i = min(ceil(max(N C_i - U0, 0) / 2^S), N)` = the number of pointers below
///    particle `i`'s edge; `K_{N-1} = N` (the last index takes what rounding leaves);
///    `marks[K_i] = i + 1` (stores only: the last, largest, `i` of equal `K` wins; `K` never
///    decreases). One integer add per particle on the loop-carried chain.
/// 2. `idx[j] = #{i : K_i <= j} = max_{k <= j} marks[k]`, a running maximum, taken over
///    blocks of [`SCAN`] in `log2(SCAN)` vector steps ([`prefix_max`]). Every index is
///    below `N` (the last particle marks nothing below `N`). On the x86-64 baseline, four
///    marks at a time in SSE2 ([`last_marks_sse2`]: the same integers).
///
/// The data-dependent merge loop this replaces mispredicted about once per particle; a
/// scalar running maximum is turned back into a branch by the compiler, and a floating-point
/// cumulative sum is a chain of 4-cycle adds.
#[inline(always)]
pub(crate) fn systematic_unchecked(
    isa: Isa,
    w: &[f64],
    u0: f64,
    marks: &mut [u32],
    idx: &mut [u32],
) {
    const TWO52: f64 = 4_503_599_627_370_496.0;
    let n = w.len();
    let bits = fixed_point_bits(n);
    let scale = (1u64 << bits) as f64;
    // U0 = floor(u0 2^S) (u0 2^S is exact: a power-of-two scaling)
    let u0_fixed = (u0 * scale) as u64;
    let round_up = (1u64 << bits) - 1;
    let n_u = n as u64;
    let marks = &mut marks[..=n];
    marks.fill(0);
    let mut cum: u64 = 0;
    for (i, &wi) in w[..n - 1].iter().enumerate() {
        // W_i = round(w_i 2^S): w_i 2^S < 2^52, so adding 2^52 rounds it to an integer
        // (ties to even) held in the low mantissa bits
        let wf = (wi * scale + TWO52).to_bits() - TWO52.to_bits();
        // C_i = C_{i-1} + W_i; K_i = min(ceil(max(N C_i - U0, 0) / 2^S), N)
        cum += wf;
        let above = (n_u * cum).saturating_sub(u0_fixed);
        let k = ((above + round_up) >> bits).min(n_u) as usize;
        marks[k] = (i + 1) as u32;
    }
    // (the last particle has K_{N-1} = N: it marks no pointer below N)
    let (idx, marks) = (&mut idx[..n], &marks[..n]);
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Baseline {
        return last_marks_sse2(marks, idx);
    }
    let _ = isa;
    let mut running = 0;
    let mut outs = idx.chunks_exact_mut(SCAN);
    let mut ins = marks.chunks_exact(SCAN);
    for (out, m) in (&mut outs).zip(&mut ins) {
        let block: &mut [u32; SCAN] = out.try_into().expect("a block of SCAN");
        block.copy_from_slice(m);
        running = prefix_max(block, running);
    }
    for (o, &m) in outs.into_remainder().iter_mut().zip(ins.remainder()) {
        running = running.max(m);
        *o = running;
    }
}

/// Block length of the running maximum.
const SCAN: usize = 16;

/// In place `b[j] = max(carry, b[0], .., b[j])` (Hillis-Steele: shifts by 1, 2, 4, 8, no
/// branches, vectorisable); returns the new carry `b[SCAN - 1]`.
#[inline(always)]
fn prefix_max(b: &mut [u32; SCAN], carry: u32) -> u32 {
    let mut shift = 1;
    while shift < SCAN {
        let prev = *b;
        for j in shift..SCAN {
            b[j] = b[j].max(prev[j - shift]);
        }
        shift *= 2;
    }
    for x in b.iter_mut() {
        *x = (*x).max(carry);
    }
    b[SCAN - 1]
}

/// Pass 2 of [`systematic_unchecked`] in SSE2 (part of every x86-64 CPU), which has no
/// unsigned 32-bit maximum (LLVM keeps [`prefix_max`] scalar there): `idx[j] = max_{k <= j}
/// marks[k]` as "the last nonzero mark up to `j`" (0 if none), which is the same integer
/// because the nonzero marks increase with `k` (`K` never decreases, so a mark at a larger
/// `k` comes from a larger `i`). Per four marks `v`: `fill(v, t) = v | (t & (v == 0))` with
/// `t` = `v` shifted up one lane, then two lanes (the last nonzero within the four), then
/// with `t` = the previous four's last value (a compare, an and and an or per step).
///
/// Not inlined: one call per resampling, and inlined, its vectors pushed the gather loop
/// after it (rust/filter/mod.rs) to spill a pointer on every particle.
#[cfg(target_arch = "x86_64")]
#[inline(never)]
#[allow(unused_unsafe)] // the intrinsics are safe functions since Rust 1.87 (MSRV 1.85)
fn last_marks_sse2(marks: &[u32], idx: &mut [u32]) {
    use std::arch::x86_64::{
        __m128i, _mm_and_si128, _mm_cmpeq_epi32, _mm_cvtsi128_si32, _mm_loadu_si128, _mm_or_si128,
        _mm_setzero_si128, _mm_shuffle_epi32, _mm_slli_si128, _mm_storeu_si128,
    };
    let n = marks.len().min(idx.len());
    // SAFETY (every block below): SSE2 is in the x86-64 baseline; the unaligned loads and
    // stores touch four in-bounds u32 (`j + 4 <= n`).
    let fill = |v: __m128i, t: __m128i| unsafe {
        _mm_or_si128(v, _mm_and_si128(t, _mm_cmpeq_epi32(v, _mm_setzero_si128())))
    };
    let mut carry = unsafe { _mm_setzero_si128() };
    let mut j = 0;
    while j + 4 <= n {
        unsafe {
            let v = _mm_loadu_si128(marks[j..j + 4].as_ptr().cast());
            let v = fill(v, _mm_slli_si128::<4>(v));
            let v = fill(v, _mm_slli_si128::<8>(v));
            let v = fill(v, carry);
            _mm_storeu_si128(idx[j..j + 4].as_mut_ptr().cast(), v);
            // the last value in every lane
            carry = _mm_shuffle_epi32::<0b11_11_11_11>(v);
        }
        j += 4;
    }
    let mut running = unsafe { _mm_cvtsi128_si32(carry) } as u32;
    for (o, &m) in idx[j..n].iter_mut().zip(&marks[j..n]) {
        running = running.max(m);
        *o = running;
    }
}

/// Brute-force definition (tests only): first `i` with `N C_i > j 2^S + U0` in the fixed
/// point of [`systematic_unchecked`] (u128, rounding by `f64::round_ties_even`), else the last.
#[cfg(test)]
fn systematic_brute_force(w: &[f64], u0: f64) -> Vec<usize> {
    let n = w.len();
    let bits = fixed_point_bits(n);
    let scale = 2f64.powi(bits as i32);
    let u0_fixed = (u0 * scale).floor() as u128;
    let cumsum: Vec<u128> = w
        .iter()
        .scan(0u128, |c, &x| {
            *c += (x * scale).round_ties_even() as u128;
            Some(*c)
        })
        .collect();
    (0..n)
        .map(|j| {
            let ptr = ((j as u128) << bits) + u0_fixed;
            cumsum
                .iter()
                .position(|&c| n as u128 * c > ptr)
                .unwrap_or(n - 1)
        })
        .collect()
}

/// Systematic resampling of normalised weights `w` with the uniform `u0` in [0, 1); indices
/// into `idx` (same length as `w`). Allocates its scratch; the filter keeps its own.
pub fn systematic_resample_into(w: &[f64], u0: f64, idx: &mut [usize]) -> CoreResult<()> {
    if w.is_empty() {
        return Err(CoreError::invalid("w", "at least 1 weight", 0));
    }
    check_len("indices", w.len(), idx.len())?;
    if !(0.0..1.0).contains(&u0) {
        return Err(CoreError::invalid("u0", "a uniform in [0, 1)", u0));
    }
    if let Some(i) = w.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
        return Err(CoreError::invalid(
            "w",
            "finite weights >= 0",
            format!("{} at index {i}", w[i]),
        ));
    }
    // the fixed point needs sum(w) < 4 (N C_i < 2^64); normalised weights sum to ~1
    let total: f64 = w.iter().sum();
    if total > 2.0 {
        return Err(CoreError::invalid(
            "w",
            "normalised weights (sum <= 2)",
            format!("a sum of {total}"),
        ));
    }
    if w.len() > u32::MAX as usize {
        return Err(CoreError::invalid("w", "fewer than 2^32 weights", w.len()));
    }
    let mut marks = vec![0; w.len() + 1];
    let mut idx32 = vec![0; w.len()];
    // (this wrapper is compiled for the baseline only)
    systematic_unchecked(Isa::Baseline, w, u0, &mut marks, &mut idx32);
    for (o, &i) in idx.iter_mut().zip(&idx32) {
        *o = i as usize;
    }
    Ok(())
}

/// Systematic resampling (allocating wrapper).
pub fn systematic_resample(w: &[f64], u0: f64) -> CoreResult<Vec<usize>> {
    let mut idx = vec![0; w.len()];
    systematic_resample_into(w, u0, &mut idx)?;
    Ok(idx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_within_one_of_n_w() {
        let n = 1000;
        let raw: Vec<f64> = (0..n)
            .map(|i| 1.0 + ((i as f64) * 0.731).sin().powi(2) * 9.0)
            .collect();
        let total: f64 = raw.iter().sum();
        let w: Vec<f64> = raw.iter().map(|x| x / total).collect();
        for &u0 in &[0.0, 0.25, 0.5, 0.999_999] {
            let idx = systematic_resample(&w, u0).unwrap();
            let mut counts = vec![0usize; n];
            for &i in &idx {
                counts[i] += 1;
            }
            for (c, wi) in counts.iter().zip(&w) {
                assert!((*c as f64 - n as f64 * wi).abs() <= 1.0 + 1e-9);
            }
            assert!(idx.windows(2).all(|p| p[0] <= p[1]));
        }
    }

    #[test]
    fn matches_the_definition() {
        let mut state = 12345u64;
        let mut uniform = || {
            // xorshift64*: deterministic test weights
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        };
        for &n in &[1usize, 2, 3, 10, 1000] {
            for trial in 0..50 {
                let raw: Vec<f64> = (0..n)
                    .map(|_| {
                        let x = uniform();
                        // many exact zeros and a few dominant particles
                        if trial % 3 == 0 && x < 0.7 {
                            0.0
                        } else {
                            x.powi(8)
                        }
                    })
                    .collect();
                let total: f64 = raw.iter().sum();
                if total == 0.0 {
                    continue;
                }
                let w: Vec<f64> = raw.iter().map(|x| x / total).collect();
                let u0 = uniform();
                assert_eq!(
                    systematic_resample(&w, u0).unwrap(),
                    systematic_brute_force(&w, u0)
                );
            }
        }
        // sums short of and beyond 1
        for w in [vec![0.3, 0.3], vec![0.5, 0.4], vec![0.6, 0.6, 0.6]] {
            for u0 in [0.0, 0.5, 0.9] {
                assert_eq!(
                    systematic_resample(&w, u0).unwrap(),
                    systematic_brute_force(&w, u0)
                );
            }
        }
    }

    #[test]
    fn agrees_with_the_pointer_form_away_from_rounding_edges() {
        // (u0 + j) / N < C_i, the textbook form, wherever no pointer is within 1e-12 of an edge
        let n = 997;
        let raw: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.37).sin().powi(6)).collect();
        let total: f64 = raw.iter().sum();
        let w: Vec<f64> = raw.iter().map(|x| x / total).collect();
        let cumsum: Vec<f64> = w
            .iter()
            .scan(0.0, |c, &x| {
                *c += x;
                Some(*c)
            })
            .collect();
        for &u0 in &[0.0, 0.123, 0.5, 0.987] {
            let idx = systematic_resample(&w, u0).unwrap();
            for (j, &i) in idx.iter().enumerate() {
                let ptr = (u0 + j as f64) / n as f64;
                if cumsum.iter().any(|c| (c - ptr).abs() < 1e-12) {
                    continue;
                }
                let textbook = cumsum.iter().position(|&c| c > ptr).unwrap_or(n - 1);
                assert_eq!(i, textbook, "pointer {j}");
            }
        }
    }

    #[test]
    fn every_path_gives_the_same_indices() {
        // the baseline's SSE2 pass (x86-64) against the portable running maximum, with runs
        // of unmarked pointers (heavy particles) and of particles without a copy
        let mut state = 99u64;
        for &n in &[1usize, 3, 4, 5, 17, 64, 1000, 1003] {
            for trial in 0..20 {
                let raw: Vec<f64> = (0..n)
                    .map(|_| {
                        state ^= state << 13;
                        state ^= state >> 7;
                        state ^= state << 17;
                        let x = (state >> 11) as f64 / (1u64 << 53) as f64;
                        if trial % 2 == 0 && x < 0.8 {
                            0.0
                        } else {
                            x.powi(1 + trial % 7)
                        }
                    })
                    .collect();
                let total: f64 = raw.iter().sum();
                if total == 0.0 {
                    continue;
                }
                let w: Vec<f64> = raw.iter().map(|x| x / total).collect();
                let u0 = (state >> 11) as f64 / (1u64 << 53) as f64;
                let run = |isa: Isa| {
                    let (mut marks, mut idx) = (vec![7; n + 1], vec![0; n]);
                    systematic_unchecked(isa, &w, u0, &mut marks, &mut idx);
                    idx
                };
                let expect = run(Isa::Avx2); // portable loop (never the SSE2 pass)
                for isa in Isa::ALL {
                    assert_eq!(run(isa), expect, "{isa} n={n}");
                }
            }
        }
    }

    #[test]
    fn degenerate_and_short_sums() {
        assert_eq!(
            systematic_resample(&[0.0, 1.0, 0.0], 0.3).unwrap(),
            vec![1, 1, 1]
        );
        // a sum short of 1 by rounding: the last pointers take the last index
        assert_eq!(systematic_resample(&[0.3, 0.3], 0.9).unwrap(), vec![1, 1]);
        assert_eq!(systematic_resample(&[1.0], 0.0).unwrap(), vec![0]);
        assert!(systematic_resample(&[0.5, 0.5], 1.0).is_err());
        assert!(systematic_resample(&[0.5, f64::NAN], 0.1).is_err());
        assert!(systematic_resample(&[], 0.1).is_err());
    }
}
