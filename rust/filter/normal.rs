//! Bulk standard-normal draws: Box-Muller over [`LANES`] interleaved Xoshiro256++ streams,
//! with branch-free polynomial `ln`, `sin` and `cos` (vectorisable, no calls, no rejection).
//!
//! Per block of `2 LANES` outputs: two steps of every lane give `LANES` pairs of 64-bit words
//! `(a, b)`; `u1 = 2 - (1 + (a >> 12) 2^-52)` in `(0, 1]`, `u2 = (b >> 12) 2^-52` in `[0, 1)`
//! (both exact); `r = sqrt(-2 ln u1)`, `theta = 2 pi u2`; output `k` of the block is
//! `r_k cos theta_k`, output `LANES + k` is `r_k sin theta_k`. `sin`/`cos` use an exact range
//! reduction on `4 u2` (quadrant `q = round(4 u2)`, `a = (4 u2 - q) pi / 2` in `[-pi/4, pi/4]`)
//! and fdlibm's minimax kernels; `ln` is [`ln_positive`]. The transform is within a few ulp
//! (~1e-15 relative) of the exact Box-Muller map, so the draws are exactly normal up to the
//! 52-bit resolution of the uniforms (`|z| <= sqrt(104 ln 2) ~ 8.49`). A request whose
//! length is not a multiple of `2 LANES` discards the rest of its last block, so a fill of
//! `n` values always consumes `ceil(n / (2 LANES))` blocks: deterministic for a seed.
//!
//! The lanes start from one Xoshiro256++ state (from `seed_from_u64(seed)`, jumped once so it
//! does not overlap the filter's own generator) and are `2^128` steps apart (the generator's
//! jump function), so the streams never overlap.

use super::likelihood::ln_positive;
use rand::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Interleaved generator lanes (two AVX-512 or four AVX2 vectors of `u64`).
pub const LANES: usize = 8;
/// Outputs per block.
pub const BLOCK: usize = 2 * LANES;

/// `LANES` Xoshiro256++ states, structure-of-arrays.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NormalStream {
    s: [[u64; LANES]; 4],
}

/// Xoshiro256++ jump polynomial (advances a state by 2^128 steps).
const JUMP: [u64; 4] = [
    0x180e_c6d3_3cfd_0aba,
    0xd5a6_1266_f0c9_392c,
    0xa958_2618_e03f_c9aa,
    0x39ab_dc45_29b1_661c,
];

#[inline(always)]
fn step(s: &mut [u64; 4]) -> u64 {
    let out = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
    let t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = s[3].rotate_left(45);
    out
}

fn jump(s: &mut [u64; 4]) {
    let mut acc = [0u64; 4];
    for &j in &JUMP {
        for b in 0..64 {
            if (j >> b) & 1 == 1 {
                for k in 0..4 {
                    acc[k] ^= s[k];
                }
            }
            step(s);
        }
    }
    *s = acc;
}

impl NormalStream {
    /// Lanes derived from `seed` (see the module documentation).
    pub fn new(seed: u64) -> Self {
        let mut g = Xoshiro256PlusPlus::seed_from_u64(seed);
        g.jump();
        let mut base = [0u64; 4];
        for x in base.iter_mut() {
            *x = g.next_u64();
        }
        if base == [0; 4] {
            // the all-zero state is a fixed point (probability 2^-256)
            base[0] = 1;
        }
        let mut s = [[0u64; LANES]; 4];
        for l in 0..LANES {
            for (row, &b) in s.iter_mut().zip(&base) {
                row[l] = b;
            }
            jump(&mut base);
        }
        Self { s }
    }

    /// One step of every lane.
    #[inline(always)]
    fn next(&mut self) -> [u64; LANES] {
        let [s0, s1, s2, s3] = &mut self.s;
        let mut out = [0u64; LANES];
        for l in 0..LANES {
            let mut st = [s0[l], s1[l], s2[l], s3[l]];
            out[l] = step(&mut st);
            s0[l] = st[0];
            s1[l] = st[1];
            s2[l] = st[2];
            s3[l] = st[3];
        }
        out
    }

    /// One block of `BLOCK` standard normals.
    #[inline(always)]
    fn block(&mut self, out: &mut [f64; BLOCK]) {
        let a = self.next();
        let b = self.next();
        let (cos_part, sin_part) = out.split_at_mut(LANES);
        for l in 0..LANES {
            let (c, s) = box_muller(a[l], b[l]);
            cos_part[l] = c;
            sin_part[l] = s;
        }
    }

    #[inline(always)]
    fn fill_body(&mut self, out: &mut [f64], offset: f64, scale: f64) {
        let mut local = self.clone();
        let mut chunks = out.chunks_exact_mut(BLOCK);
        let mut buf = [0.0; BLOCK];
        for c in &mut chunks {
            local.block(&mut buf);
            for (o, z) in c.iter_mut().zip(&buf) {
                *o = offset + scale * z;
            }
        }
        let rest = chunks.into_remainder();
        if !rest.is_empty() {
            local.block(&mut buf);
            for (o, z) in rest.iter_mut().zip(&buf) {
                *o = offset + scale * z;
            }
        }
        *self = local;
    }

    /// `out[i] = offset + scale * z_i`, `z_i ~ N(0, 1)` (see the module documentation).
    pub fn fill(&mut self, out: &mut [f64], offset: f64, scale: f64) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the running CPU supports AVX-512F (checked just above).
            return unsafe { self.fill_avx512(out, offset, scale) };
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the running CPU supports AVX2 (checked just above).
            return unsafe { self.fill_avx2(out, offset, scale) };
        }
        self.fill_body(out, offset, scale)
    }

    /// [`fill_body`](Self::fill_body) compiled for AVX-512F (same operations: bit-identical;
    /// one vector holds all lanes, and the rotations are single instructions).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn fill_avx512(&mut self, out: &mut [f64], offset: f64, scale: f64) {
        self.fill_body(out, offset, scale)
    }

    /// [`fill_body`](Self::fill_body) compiled for AVX2 (same operations: bit-identical).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn fill_avx2(&mut self, out: &mut [f64], offset: f64, scale: f64) {
        self.fill_body(out, offset, scale)
    }
}

/// Box-Muller pair from two 64-bit words: `(r cos theta, r sin theta)`.
#[inline(always)]
fn box_muller(a: u64, b: u64) -> (f64, f64) {
    const ONE: u64 = 0x3ff0_0000_0000_0000;
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: round to nearest
                                                // u1 = 2 - [1, 2) in (0, 1], exact
    let u1 = 2.0 - f64::from_bits((a >> 12) | ONE);
    // t = 4 u2 in [0, 4), exact
    let t = 4.0 * (f64::from_bits((b >> 12) | ONE) - 1.0);
    let r = (-2.0 * ln_positive(u1)).sqrt();
    // quadrant q = round(t) in {0, .., 4}, a = (t - q) pi / 2 in [-pi/4, pi/4]
    let q = (t + MAGIC) - MAGIC;
    let x = (t - q) * std::f64::consts::FRAC_PI_2;
    let (s, c) = sin_cos_kernel(x);
    // theta = q pi / 2 + x
    let odd = q == 1.0 || q == 3.0;
    let (cq, sq) = if odd { (s, c) } else { (c, s) };
    let neg_c = q == 1.0 || q == 2.0;
    let neg_s = q == 2.0 || q == 3.0;
    let cos_t = if neg_c { -cq } else { cq };
    let sin_t = if neg_s { -sq } else { sq };
    (r * cos_t, r * sin_t)
}

/// `(sin x, cos x)` for `|x| <= pi/4` (fdlibm `__kernel_sin` / `__kernel_cos`, < 1 ulp).
#[inline(always)]
#[allow(clippy::excessive_precision)] // fdlibm's decimal literals, kept verbatim
fn sin_cos_kernel(x: f64) -> (f64, f64) {
    const S1: f64 = -1.666_666_666_666_663_243_48e-01;
    const S2: f64 = 8.333_333_333_322_489_461_24e-03;
    const S3: f64 = -1.984_126_982_985_794_931_34e-04;
    const S4: f64 = 2.755_731_370_707_006_767_89e-06;
    const S5: f64 = -2.505_076_025_340_686_341_95e-08;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    const C1: f64 = 4.166_666_666_666_660_190_37e-02;
    const C2: f64 = -1.388_888_888_887_410_957_49e-03;
    const C3: f64 = 2.480_158_728_947_672_941_78e-05;
    const C4: f64 = -2.755_731_435_139_066_330_35e-07;
    const C5: f64 = 2.087_572_321_298_174_827_90e-09;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let z = x * x;
    // sin x = x + x^3 (S1 + z (S2 + ... ))
    let rs = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    let sin = x + (z * x) * (S1 + z * rs);
    // cos x = 1 - z/2 + z^2 (C1 + z (C2 + ...)), with fdlibm's compensation
    let rc = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let cos = w + (((1.0 - w) - hz) + z * rc);
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Standard normal CDF via erfc (Abramowitz-Stegun 7.1.26 is too coarse; use a series /
    /// continued fraction through libm-free numerics: Phi(x) = 0.5 erfc(-x / sqrt 2)).
    fn phi(x: f64) -> f64 {
        0.5 * erfc(-x / std::f64::consts::SQRT_2)
    }

    /// erfc by Numerical Recipes' Chebyshev fit (|rel err| < 1.2e-7), ample for a KS test.
    fn erfc(x: f64) -> f64 {
        let z = x.abs();
        let t = 1.0 / (1.0 + 0.5 * z);
        let r = t
            * (-z * z - 1.265_512_23
                + t * (1.000_023_68
                    + t * (0.374_091_96
                        + t * (0.096_784_18
                            + t * (-0.186_288_06
                                + t * (0.278_868_07
                                    + t * (-1.135_203_98
                                        + t * (1.488_515_87
                                            + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
                .exp();
        if x >= 0.0 {
            r
        } else {
            2.0 - r
        }
    }

    #[test]
    fn kernels_match_libm() {
        let mut worst_sc: f64 = 0.0;
        for i in 0..=100_000 {
            let x = -std::f64::consts::FRAC_PI_4 + std::f64::consts::FRAC_PI_2 * i as f64 / 1e5;
            let (s, c) = sin_cos_kernel(x);
            worst_sc = worst_sc.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst_sc < 4e-16, "sin/cos error {worst_sc}");
        // the whole transform against the libm Box-Muller map
        let mut g = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut worst: f64 = 0.0;
        for _ in 0..100_000 {
            let (a, b) = (g.next_u64(), g.next_u64());
            let (c, s) = box_muller(a, b);
            let u1 = 2.0 - f64::from_bits((a >> 12) | 0x3ff0_0000_0000_0000);
            let u2 = f64::from_bits((b >> 12) | 0x3ff0_0000_0000_0000) - 1.0;
            let r = (-2.0 * u1.ln()).sqrt();
            let th = std::f64::consts::TAU * u2;
            let (ec, es) = (r * th.cos(), r * th.sin());
            worst = worst.max((c - ec).abs() / r.max(1e-300));
            worst = worst.max((s - es).abs() / r.max(1e-300));
        }
        assert!(worst < 1e-13, "transform error {worst}");
        // edge words: u1 = 1 (r = 0), smallest u1, quadrant boundaries
        for &(a, b) in &[
            (0u64, 0u64),
            (u64::MAX, u64::MAX),
            (u64::MAX, 1 << 62),
            (7, 3 << 62),
        ] {
            let (c, s) = box_muller(a, b);
            assert!(c.is_finite() && s.is_finite());
            assert!(c.hypot(s) <= 8.5);
        }
    }

    #[test]
    fn draws_are_standard_normal() {
        let n = 100_000;
        let mut g = NormalStream::new(42);
        let mut z = vec![0.0; n];
        g.fill(&mut z, 0.0, 1.0);
        let nf = n as f64;
        let mean = z.iter().sum::<f64>() / nf;
        let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / nf;
        let m3 = z.iter().map(|x| (x - mean).powi(3)).sum::<f64>() / nf;
        let m4 = z.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / nf;
        assert!(mean.abs() < 0.015, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
        assert!(m3.abs() < 0.05, "third moment {m3}");
        assert!((m4 - 3.0).abs() < 0.1, "fourth moment {m4}");
        // Kolmogorov-Smirnov against Phi: D < 1.63 / sqrt(n) (alpha = 0.01)
        let mut s = z.clone();
        s.sort_by(f64::total_cmp);
        let d = s
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let f = phi(x);
                (f - i as f64 / nf)
                    .abs()
                    .max(((i + 1) as f64 / nf - f).abs())
            })
            .fold(0.0, f64::max);
        assert!(d < 1.63 / nf.sqrt(), "KS statistic {d}");
        // tails: P(|z| > 4) = 6.33e-5, ~6.3 expected; beyond 3 sigma: 270
        let beyond4 = z.iter().filter(|x| x.abs() > 4.0).count();
        let beyond3 = z.iter().filter(|x| x.abs() > 3.0).count();
        assert!((1..=20).contains(&beyond4), "beyond 4 sigma: {beyond4}");
        assert!((200..=340).contains(&beyond3), "beyond 3 sigma: {beyond3}");
        // cos and sin halves are uncorrelated
        let corr = z
            .chunks_exact(BLOCK)
            .map(|b| (0..LANES).map(|k| b[k] * b[LANES + k]).sum::<f64>())
            .sum::<f64>()
            / (nf / 2.0);
        assert!(corr.abs() < 0.02, "cos/sin correlation {corr}");
    }

    #[test]
    fn deterministic_and_lanes_differ() {
        let mut a = NormalStream::new(7);
        let mut b = NormalStream::new(7);
        let mut c = NormalStream::new(8);
        let (mut x, mut y, mut w) = (vec![0.0; 1000], vec![0.0; 1000], vec![0.0; 1000]);
        for _ in 0..3 {
            a.fill(&mut x, 1.0, 2.0);
            b.fill(&mut y, 1.0, 2.0);
            c.fill(&mut w, 1.0, 2.0);
            assert_eq!(x, y);
            assert_ne!(x, w);
        }
        // partial blocks consume whole blocks
        let mut p = NormalStream::new(9);
        let mut q = NormalStream::new(9);
        let mut short = vec![0.0; 5];
        let mut full = vec![0.0; BLOCK];
        p.fill(&mut short, 0.0, 1.0);
        q.fill(&mut full, 0.0, 1.0);
        assert_eq!(short[..], full[..5]);
        assert_eq!(p, q);
        // the body and the dispatched fill agree
        let mut r = NormalStream::new(11);
        let mut s = NormalStream::new(11);
        let (mut u, mut v) = (vec![0.0; 100], vec![0.0; 100]);
        r.fill(&mut u, 0.5, 0.1);
        s.fill_body(&mut v, 0.5, 0.1);
        assert_eq!(u, v);
        // lanes are distinct streams
        let mut t = NormalStream::new(1);
        let first = t.next();
        for i in 0..LANES {
            for j in 0..i {
                assert_ne!(first[i], first[j]);
            }
        }
    }
}
