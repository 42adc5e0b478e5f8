//! Scalar maths the kernels share: angle wrapping and the branch-free, vectorisable `exp` and
//! `ln` of the weight and likelihood loops (selects only, no calls, so the compiler can keep
//! them in SIMD registers), and `ln Gamma` for the Student-t normaliser.

use std::f64::consts::{PI, TAU};

/// `1.5 * 2^52`: `(x + ROUND_MAGIC) - ROUND_MAGIC` rounds `x` to the nearest integer (half to
/// even) for `|x| < 2^51`, and the integer sits in the low mantissa bits of `x + ROUND_MAGIC`.
pub(crate) const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// `1 / i!` for `i = 13, 12, ..., 0`: the Taylor coefficients of `exp`, highest power first.
const INV_FACTORIALS: [f64; 14] = [
    1.0 / 6_227_020_800.0,
    1.0 / 479_001_600.0,
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
    1.0,
];

/// `1 / (2i + 1)` for `i = 9, 8, ..., 1`: the series of `atanh(f) / f - 1` in `f^2`, highest
/// power first.
const INV_ODD: [f64; 9] = [
    1.0 / 19.0,
    1.0 / 17.0,
    1.0 / 15.0,
    1.0 / 13.0,
    1.0 / 11.0,
    1.0 / 9.0,
    1.0 / 7.0,
    1.0 / 5.0,
    1.0 / 3.0,
];

/// Horner's scheme `(((c0 x + c1) x + c2) x + ...)`, coefficients highest power first; a
/// fixed-length loop the compiler unrolls (the same operations in the same order as writing
/// it out).
#[inline(always)]
fn horner<const N: usize>(coefficients: &[f64; N], x: f64) -> f64 {
    let mut p = coefficients[0];
    for &c in &coefficients[1..] {
        p = p * x + c;
    }
    p
}

/// [`horner`] of `L` values, each coefficient's step over all the lanes before the next (the
/// same operations per lane, so the same bits; the lanes' chains run side by side).
#[inline(always)]
fn horner_lanes<const N: usize, const L: usize>(coefficients: &[f64; N], x: &[f64; L]) -> [f64; L] {
    let mut p = [coefficients[0]; L];
    for &c in &coefficients[1..] {
        for k in 0..L {
            p[k] = p[k] * x[k] + c;
        }
    }
    p
}

/// fdlibm's split `ln 2 = LN2_HI + LN2_LO`, `LN2_HI` with 32 trailing zero bits (so `k LN2_HI`
/// is exact for the exponents of an `f64`).
pub(crate) const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
/// See [`LN2_HI`].
pub(crate) const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

/// The weight of the newest sample in an exponential average with time constant `tau_s` over
/// samples `dt_s` apart: `alpha = 1 - exp(-dt / tau)`, the continuous-time average
/// `d avg / dt = (x - avg) / tau` sampled (so the memory in seconds does not depend on the
/// rate). `dt_s` is clamped to `[0, tau_s]` (NaN: 0, nothing learnt): no one sample more than
/// `1 - 1/e` of the average. `-expm1(-x)` is `1 - exp(-x)` without the cancellation at small `x`.
#[inline]
pub fn ema_weight(dt_s: f64, tau_s: f64) -> f64 {
    // (NaN compares false: 0)
    let dt = if dt_s > 0.0 { dt_s.min(tau_s) } else { 0.0 };
    -(-dt / tau_s).exp_m1()
}

/// An exponential average's step: `avg <- (1 - alpha) avg + alpha x`; the first value
/// (`avg` NaN: none yet) is `x`.
#[inline]
pub fn ema_step(avg: f64, x: f64, alpha: f64) -> f64 {
    if avg.is_finite() {
        (1.0 - alpha) * avg + alpha * x
    } else {
        x
    }
}

/// Wraps an angle to (-pi, pi]: `wrap(x) = x - 2 pi round(x / 2 pi)`, then the edge -pi -> pi.
///
/// Branch-free and vectorisable with plain SSE2: the rounding uses the `1.5 * 2^52` magic
/// constant (round half to even), exact for |x| < 2^51 * 2 pi; NaN propagates. The two edge
/// corrections subtract a masked constant (`r - 2 pi` or `r - 0`, and `r - (-2 pi)` or
/// `r - 0`) instead of selecting between `r` and `r -+ 2 pi`: the same bits (`r - 0 = r` for
/// every `r`, -0 included; `r - (-2 pi) = r + 2 pi` exactly), and on SSE2, which has no blend,
/// a compare and an and instead of a compare and three logical operations.
#[inline(always)]
pub fn wrap_rad(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    // k = round(x / 2 pi)
    let k = (x * (1.0 / TAU) + ROUND_MAGIC) - ROUND_MAGIC;
    // r = x - 2 pi k, in [-pi, pi] up to rounding
    let r = x - TAU * k;
    // r > pi: r - 2 pi
    let r = r - masked(r > PI, TAU);
    // r <= -pi: r + 2 pi
    r - masked(r <= -PI, -TAU)
}

/// `if c { x } else { 0.0 }` as an and of `x`'s bits with a mask, so that the compiler emits
/// a compare and an and rather than folding a subtraction of it back into a select.
#[inline(always)]
fn masked(c: bool, x: f64) -> f64 {
    f64::from_bits(x.to_bits() & (c as u64).wrapping_neg())
}

/// Relative log weight below which a particle's weight is exactly 0.
pub const EXP_CUTOFF: f64 = -700.0;

/// `exp(x)` for `x <= 0` (weights relative to their maximum), branch-free and vectorisable.
///
/// `exp(x) = 2^k exp(r)`, `k = round(x / ln 2)`, `r = x - k ln 2` (Cody-Waite split of ln 2),
/// `exp(r)` by its Taylor series to `r^13` (truncation < 2e-16 for |r| <= ln 2 / 2), `2^k`
/// assembled in the exponent bits. Within a few ulp of `f64::exp` on [-700, 0]; exactly 0
/// below -700 (`exp(-700) ~ 1e-304`: a particle that much less likely than the best one has
/// no weight, and no subnormal numbers, which are ~100x slower, ever reach the weight
/// arithmetic); NaN propagates.
#[inline(always)]
pub fn exp_non_positive(x: f64) -> f64 {
    const LOG2_E: f64 = std::f64::consts::LOG2_E;
    let xc = if x < EXP_CUTOFF { EXP_CUTOFF } else { x };
    // k = round(x / ln 2), as a float and in the low mantissa bits of kf + ROUND_MAGIC
    let shifted = xc * LOG2_E + ROUND_MAGIC;
    let kf = shifted - ROUND_MAGIC;
    // r = x - k ln 2
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    // exp(r) = sum_{i<=13} r^i / i!  (Horner)
    let p = horner(&INV_FACTORIALS, r);
    // 2^k from the exponent bits: (k + 1023) << 52, k in [-1022, 0]
    let k = (shifted.to_bits() as i64).wrapping_sub(ROUND_MAGIC.to_bits() as i64);
    let scale = f64::from_bits((k.wrapping_add(1023) as u64) << 52);
    let e = p * scale;
    // below the cutoff: 0 (a select; NaN propagates through xc)
    if x < EXP_CUTOFF {
        0.0
    } else {
        e
    }
}

/// [`exp_non_positive`] of `L` values at once, each step of it over all the lanes before the
/// next (the same operations per lane, so the same bits): `L / 2` independent SSE2 vectors
/// side by side, so that the polynomial's chain of dependent multiply-adds of one vector does
/// not leave the two-lane path waiting (the wider paths hold the lanes in fewer registers).
#[inline(always)]
pub fn exp_non_positive_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
    const LOG2_E: f64 = std::f64::consts::LOG2_E;
    let xc = x.map(|v| if v < EXP_CUTOFF { EXP_CUTOFF } else { v });
    let shifted = xc.map(|v| v * LOG2_E + ROUND_MAGIC);
    let mut r = [0.0; L];
    for k in 0..L {
        let kf = shifted[k] - ROUND_MAGIC;
        r[k] = (xc[k] - kf * LN2_HI) - kf * LN2_LO;
    }
    let p = horner_lanes(&INV_FACTORIALS, &r);
    let mut out = [0.0; L];
    for k in 0..L {
        let e = (shifted[k].to_bits() as i64).wrapping_sub(ROUND_MAGIC.to_bits() as i64);
        let scale = f64::from_bits((e.wrapping_add(1023) as u64) << 52);
        out[k] = if x[k] < EXP_CUTOFF { 0.0 } else { p[k] * scale };
    }
    out
}

/// `ln x` for `x > 0`, branch-free and vectorisable (selects, no calls).
///
/// `x = 2^e m` with `m` in `[sqrt(1/2), sqrt(2))`, `ln x = e ln 2 + 2 atanh(f)`,
/// `f = (m - 1) / (m + 1)` (|f| <= 0.1716), `atanh(f) = sum_{i<=9} f^(2i+1) / (2i+1)`
/// (truncation < 1e-17 relative). Within a few ulp of `f64::ln`; subnormal inputs are scaled
/// by 2^54 first; `ln 0 = -inf`, `ln(+inf) = +inf`, negative or NaN: NaN.
#[inline(always)]
pub fn ln_positive(x: f64) -> f64 {
    const TWO54: f64 = 18_014_398_509_481_984.0;
    let sub = x < f64::MIN_POSITIVE;
    let xs = if sub { x * TWO54 } else { x };
    let (m, mut e) = ln_split(xs);
    if sub {
        e -= 54.0;
    }
    let r = ln_assemble(m, e);
    if x == 0.0 {
        f64::NEG_INFINITY
    } else if x == f64::INFINITY {
        x
    } else if x > 0.0 {
        r
    } else {
        f64::NAN
    }
}

/// [`ln_positive`] for `x >= 1` (the likelihoods' `ln(1 + r^2 / (nu sigma^2))` and their
/// log-sum-exp tails `ln(1 + sum ..)`): its bits, without the work of the cases that cannot
/// occur there (subnormal, zero, negative); `+inf` gives `+inf`, NaN a NaN.
#[inline(always)]
pub fn ln_at_least_one(x: f64) -> f64 {
    let (m, e) = ln_split(x);
    let r = ln_assemble(m, e);
    // (`x <= MAX` is one ordered compare, false for +inf and NaN)
    if x <= f64::MAX {
        r
    } else {
        x
    }
}

/// [`ln_at_least_one`] of `L` values at once, each step over all the lanes before the next
/// (the same operations per lane, so the same bits; see [`exp_non_positive_lanes`]).
#[inline(always)]
pub fn ln_at_least_one_lanes<const L: usize>(x: [f64; L]) -> [f64; L] {
    let (mut m, mut e) = ([0.0; L], [0.0; L]);
    for k in 0..L {
        (m[k], e[k]) = ln_split(x[k]);
    }
    // ln_assemble, step by step over the lanes
    let f: [f64; L] = std::array::from_fn(|k| (m[k] - 1.0) / (m[k] + 1.0));
    let f2 = f.map(|v| v * v);
    let p = horner_lanes(&INV_ODD, &f2);
    let mut out = [0.0; L];
    for k in 0..L {
        let ln_m = 2.0 * f[k] + 2.0 * f[k] * (f2[k] * p[k]);
        let r = e[k] * LN2_HI + (ln_m + e[k] * LN2_LO);
        out[k] = if x[k] <= f64::MAX { r } else { x[k] };
    }
    out
}

/// `(m, e)` with `x = 2^e m`, `m` in `[sqrt(1/2), sqrt(2))`, for a normal `x > 0`.
///
/// Without a comparison or select: adding `C = bits(1) - bits(sqrt(1/2))` to the bits of `x`
/// carries into the exponent field exactly when the mantissa is at least `sqrt 2`'s, so the
/// sum's exponent field is the biased `e + 1023` (one up for those mantissas) and its mantissa
/// field plus `bits(sqrt(1/2))` is `m` (`1.M`, or `1.M / 2`): the values of halving
/// `m >= sqrt 2` and bumping `e`, exactly.
#[inline(always)]
fn ln_split(x: f64) -> (f64, f64) {
    const EXP_MAGIC: f64 = 4_503_599_627_370_496.0; // 2^52
    const SQRT_HALF_BITS: u64 = 0x3fe6_a09e_667f_3bcd; // (sqrt 2) / 2
    const ONE_BITS: u64 = 0x3ff0_0000_0000_0000;
    let t = x.to_bits().wrapping_add(ONE_BITS - SQRT_HALF_BITS);
    let m = f64::from_bits((t & 0x000f_ffff_ffff_ffff).wrapping_add(SQRT_HALF_BITS));
    // the biased exponent as a float: 2^52 + e_biased has e_biased in its low mantissa bits
    // (t >> 52 <= 2048 for x >= 0; a negative x sets bit 11, and its result is discarded)
    let e = f64::from_bits((t >> 52) | EXP_MAGIC.to_bits()) - (EXP_MAGIC + 1023.0);
    (m, e)
}

/// `ln(2^e m) = e ln 2 + 2 atanh(f)`, `f = (m - 1) / (m + 1)`.
#[inline(always)]
fn ln_assemble(m: f64, e: f64) -> f64 {
    let f = (m - 1.0) / (m + 1.0);
    let f2 = f * f;
    let p = horner(&INV_ODD, f2);
    // 2 f (1 + f^2 p), assembled with the split e ln 2 for accuracy
    let ln_m = 2.0 * f + 2.0 * f * (f2 * p);
    e * LN2_HI + (ln_m + e * LN2_LO)
}

/// `ln Gamma(x)` for `x > 0` (Lanczos, g = 7, 9 coefficients; ~1e-15 relative).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection: Gamma(x) Gamma(1 - x) = pi / sin(pi x)
        return (PI / (PI * x).sin()).abs().ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (TAU).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_maps_into_half_open_interval() {
        for &x in &[0.0, 1.0, -1.0, 3.0, -3.0, 7.0, -7.0, 100.0, -100.0, 1e6] {
            let r = wrap_rad(x);
            assert!(r > -PI && r <= PI, "{x} -> {r}");
            let k = (x - r) / (2.0 * PI);
            assert!((k - k.round()).abs() < 1e-9, "{x} -> {r}");
        }
        assert_eq!(wrap_rad(PI), PI);
        assert_eq!(wrap_rad(-PI), PI);
        assert!(wrap_rad(f64::NAN).is_nan());
    }

    /// `wrap_rad` as it was written before the masked corrections (two selects): the
    /// reference for its bits.
    fn wrap_rad_by_selects(x: f64) -> f64 {
        let k = (x * (1.0 / TAU) + ROUND_MAGIC) - ROUND_MAGIC;
        let r = x - TAU * k;
        let r = if r > PI { r - TAU } else { r };
        if r <= -PI {
            r + TAU
        } else {
            r
        }
    }

    #[test]
    fn wrap_gives_the_bits_of_the_select_form() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut xs = vec![
            0.0,
            -0.0,
            PI,
            -PI,
            TAU,
            -TAU,
            3.0 * PI,
            -3.0 * PI,
            1e300,
            f64::NAN,
        ];
        for k in -40..=40 {
            // the edges: odd multiples of pi and their neighbours
            let edge = f64::from(2 * k + 1) * PI;
            xs.extend([edge, edge.next_up(), edge.next_down(), -edge]);
        }
        for _ in 0..20_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            xs.push((state >> 11) as f64 * 2f64.powi(-53) * 200.0 - 100.0);
        }
        for x in xs {
            let (a, b) = (wrap_rad(x), wrap_rad_by_selects(x));
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{x:e}"
            );
        }
    }

    #[test]
    fn wrap_near_plus_minus_pi() {
        let e = 1e-9;
        assert!((wrap_rad(PI - e) - (PI - e)).abs() < 1e-12);
        assert!((wrap_rad(PI + e) - (-PI + e)).abs() < 1e-12);
        assert!((wrap_rad(-PI + e) - (-PI + e)).abs() < 1e-12);
        assert!((wrap_rad(-PI - e) - (PI - e)).abs() < 1e-12);
        assert!((wrap_rad(3.0 * PI - e) - (PI - e)).abs() < 1e-9);
    }

    #[test]
    fn fast_exp_matches_std_exp() {
        let mut max_rel: f64 = 0.0;
        for i in 0..=200_000 {
            let x = EXP_CUTOFF * (i as f64 / 200_000.0).powi(3);
            let (a, b) = (exp_non_positive(x), x.exp());
            max_rel = max_rel.max(((a - b) / b).abs());
        }
        assert!(max_rel < 1e-15, "max relative error {max_rel}");
        assert_eq!(exp_non_positive(0.0), 1.0);
        assert_eq!(exp_non_positive(-1e6), 0.0);
        assert_eq!(exp_non_positive(f64::NEG_INFINITY), 0.0);
        assert!(exp_non_positive(f64::NAN).is_nan());
    }

    #[test]
    fn exp_lanes_give_the_bits_of_exp() {
        let mut xs: Vec<f64> = (0..=20_000)
            .map(|i| EXP_CUTOFF * 1.01 * (f64::from(i) / 20_000.0).powi(3))
            .collect();
        xs.extend([
            0.0,
            -0.0,
            EXP_CUTOFF,
            EXP_CUTOFF.next_up(),
            -1e300,
            f64::NEG_INFINITY,
        ]);
        xs.push(f64::NAN);
        assert_lanes_give_the_scalar_bits(&xs, 0.0, exp_non_positive_lanes, exp_non_positive);
    }

    /// `lanes` over `xs` in chunks of 8 (the last padded with `fill`) against `scalar`, value
    /// by value: the same bits (NaN: any NaN).
    fn assert_lanes_give_the_scalar_bits(
        xs: &[f64],
        fill: f64,
        lanes: impl Fn([f64; 8]) -> [f64; 8],
        scalar: impl Fn(f64) -> f64,
    ) {
        for chunk in xs.chunks(8) {
            let mut x = [fill; 8];
            x[..chunk.len()].copy_from_slice(chunk);
            for (a, &v) in lanes(x).iter().zip(&x) {
                let b = scalar(v);
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "{v:e}"
                );
            }
        }
    }

    #[test]
    fn ln_lanes_give_the_bits_of_ln() {
        let mut xs: Vec<f64> = (0..20_000)
            .map(|i| 1.0 + (f64::from(i) * 0.37).powi(5))
            .collect();
        xs.extend([
            1.0,
            1.0f64.next_up(),
            std::f64::consts::SQRT_2,
            f64::MAX,
            f64::INFINITY,
        ]);
        xs.push(f64::NAN);
        assert_lanes_give_the_scalar_bits(&xs, 1.0, ln_at_least_one_lanes, ln_at_least_one);
    }

    /// `ln_positive` as it was written before the exponent trick (the mantissa halved and the
    /// exponent bumped by selects): the reference for its bits.
    fn ln_positive_by_selects(x: f64) -> f64 {
        const TWO54: f64 = 18_014_398_509_481_984.0;
        const EXP_MAGIC: f64 = 4_503_599_627_370_496.0;
        let sub = x < f64::MIN_POSITIVE;
        let xs = if sub { x * TWO54 } else { x };
        let bits = xs.to_bits();
        let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
        let mut e =
            f64::from_bits(((bits >> 52) & 0x7ff) | EXP_MAGIC.to_bits()) - (EXP_MAGIC + 1023.0);
        if sub {
            e -= 54.0;
        }
        let big = m >= std::f64::consts::SQRT_2;
        m = if big { 0.5 * m } else { m };
        e = if big { e + 1.0 } else { e };
        let f = (m - 1.0) / (m + 1.0);
        let f2 = f * f;
        let p = horner(&INV_ODD, f2);
        let ln_m = 2.0 * f + 2.0 * f * (f2 * p);
        let r = e * LN2_HI + (ln_m + e * LN2_LO);
        if x == 0.0 {
            f64::NEG_INFINITY
        } else if x == f64::INFINITY {
            x
        } else if x > 0.0 {
            r
        } else {
            f64::NAN
        }
    }

    #[test]
    fn ln_gives_the_bits_of_the_select_form() {
        let same = |x: f64| {
            let (a, b) = (ln_positive(x), ln_positive_by_selects(x));
            a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
        };
        // every exponent, mantissas on both sides of sqrt 2's (and at it), subnormals
        let sqrt2_mantissa = std::f64::consts::SQRT_2.to_bits() & 0x000f_ffff_ffff_ffff;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for exponent in 0..2047u64 {
            for mantissa in [0, 1, sqrt2_mantissa - 1, sqrt2_mantissa, sqrt2_mantissa + 1]
                .into_iter()
                .chain((0..40).map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    state & 0x000f_ffff_ffff_ffff
                }))
            {
                let x = f64::from_bits((exponent << 52) | mantissa);
                assert!(same(x), "{x:e}");
                assert!(same(-x), "{:e}", -x);
            }
        }
        for x in [
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            1.0,
            1.5,
            2.0,
        ] {
            assert!(same(x), "{x}");
        }
        // the x >= 1 form: the same bits from 1 to +inf
        for exponent in 1023..2047u64 {
            for mantissa in [
                0,
                1,
                sqrt2_mantissa - 1,
                sqrt2_mantissa,
                0x000f_ffff_ffff_ffff,
            ] {
                let x = f64::from_bits((exponent << 52) | mantissa);
                assert_eq!(
                    ln_at_least_one(x).to_bits(),
                    ln_positive(x).to_bits(),
                    "{x:e}"
                );
            }
        }
        assert_eq!(ln_at_least_one(f64::INFINITY), f64::INFINITY);
        assert!(ln_at_least_one(f64::NAN).is_nan());
    }

    #[test]
    fn fast_ln_and_ln_gamma_are_accurate() {
        let mut max_rel: f64 = 0.0;
        for i in 1..=100_000 {
            let x = (i as f64 * 1e-3).powi(7) * 1e-12;
            let (a, b) = (ln_positive(x), x.ln());
            max_rel = max_rel.max(((a - b) / b.abs().max(1e-300)).abs().min((a - b).abs()));
        }
        assert!(max_rel < 4e-16, "{max_rel}");
        assert_eq!(ln_positive(1.0), 0.0);
        assert!((ln_positive(5e-324) - 5e-324f64.ln()).abs() < 1e-12);
        assert_eq!(ln_positive(0.0), f64::NEG_INFINITY);
        assert_eq!(ln_positive(f64::INFINITY), f64::INFINITY);
        assert!(ln_positive(-1.0).is_nan() && ln_positive(f64::NAN).is_nan());
        assert!(ln_gamma(1.0).abs() < 1e-14 && ln_gamma(2.0).abs() < 1e-14);
        assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-14);
        assert!((ln_gamma(10.0) - 362_880f64.ln()).abs() < 1e-12);
    }
}
