//! Bulk standard-normal draws: single-precision Box-Muller over [`LANES`] interleaved
//! Xoshiro256++ streams, with branch-free polynomial `ln`, `sin` and `cos` (vectorisable, no
//! calls, no rejection, no division).
//!
//! Why single precision: these are the filter's process-noise draws (millimetres), where a
//! relative error of 1e-7 in a draw is far below anything the constant-velocity model can
//! mean; `f32` halves the work per vector and each 64-bit word gives a whole pair.
//!
//! Per block of [`BLOCK`] outputs: two steps of every lane give [`PAIRS`] 64-bit words; word
//! `k` gives the pair `k`: its low 32 bits `a` make `u1 = ((a >> 1) + 1/2) 2^-31` in
//! `[2^-32, 1]`, its high 24 bits `b` make `u2 = b 2^-24` in `[0, 1)` (both exact before the
//! `f32` rounding of `a >> 1`); `r = sqrt(-2 ln u1)`, `theta = 2 pi u2`; output `k` of the
//! block is `r_k cos theta_k`, output `PAIRS + k` is `r_k sin theta_k`, widened to `f64`.
//! `sin`/`cos` use an exact range reduction on `4 u2` (quadrant `q = round(4 u2)`,
//! `x = (4 u2 - q) pi / 2` in `[-pi/4, pi/4]`) and Cephes' `sinf`/`cosf` kernels; `ln` is
//! Cephes' `logf` polynomial. The transform is within ~1e-6 relative of the exact Box-Muller
//! map of the same uniforms; the tails reach `|z| <= sqrt(64 ln 2) ~ 6.66` (the mass beyond
//! is 3e-11). A request whose length is not a multiple of [`BLOCK`] discards the rest of its
//! last block, so a fill of `n` values always consumes `ceil(n / BLOCK)` blocks:
//! deterministic for a seed, and bit-identical on every instruction set (IEEE `f32`/`f64`
//! operations only, no fused multiply-add).
//!
//! The lanes start from one Xoshiro256++ state (from `seed_from_u64(seed)`, jumped once so it
//! does not overlap the filter's own generator) and are `2^128` steps apart (the generator's
//! jump function), so the streams never overlap.

use crate::isa::{Isa, Kernel};
use rand::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Interleaved generator lanes (one AVX-512 or two AVX2 vectors of `u64`).
pub const LANES: usize = 8;
/// Box-Muller pairs per block (two steps of every lane; one AVX-512 vector of `f32`).
pub const PAIRS: usize = 2 * LANES;
/// Outputs per block.
pub const BLOCK: usize = 2 * PAIRS;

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

/// Lanes per group of [`NormalStream::next_two`].
const GROUP: usize = 2;
const _: () = assert!(LANES % GROUP == 0, "groups tile the lanes");

/// [`step`] of every lane of a group (structure of arrays: `s[k][lane]`), one operation over
/// the group's lanes at a time (the operations of `step`, in its order, per lane).
#[inline(always)]
fn step_group(s: &mut [[u64; GROUP]; 4]) -> [u64; GROUP] {
    let [s0, s1, s2, s3] = s;
    let mut out = [0u64; GROUP];
    let mut t = [0u64; GROUP];
    for l in 0..GROUP {
        out[l] = s0[l]
            .wrapping_add(s3[l])
            .rotate_left(23)
            .wrapping_add(s0[l]);
        t[l] = s1[l] << 17;
    }
    for l in 0..GROUP {
        s2[l] ^= s0[l];
        s3[l] ^= s1[l];
    }
    for l in 0..GROUP {
        s1[l] ^= s2[l];
        s0[l] ^= s3[l];
    }
    for l in 0..GROUP {
        s2[l] ^= t[l];
        s3[l] = s3[l].rotate_left(45);
    }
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

    /// Two steps of every lane: `(first words, second words)`. The lanes run in groups of
    /// [`GROUP`] (one SSE2/NEON vector of `u64`), both steps of a group before the next, each
    /// operation over the group's lanes at once: a group's state is four vectors, so SSE2's
    /// sixteen registers do not spill, and the groups, independent and alike, are
    /// merged into wider vectors where the instruction set has them (all eight lanes in one
    /// AVX-512 vector). The lanes are independent, so the words are those of lane-by-lane
    /// passes.
    #[inline(always)]
    fn next_two(&mut self) -> ([u64; LANES], [u64; LANES]) {
        let (mut first, mut second) = ([0u64; LANES], [0u64; LANES]);
        for g in (0..LANES).step_by(GROUP) {
            let lanes = g..g + GROUP;
            let mut st = [[0u64; GROUP]; 4];
            for (group, row) in st.iter_mut().zip(&self.s) {
                group.copy_from_slice(&row[lanes.clone()]);
            }
            first[lanes.clone()].copy_from_slice(&step_group(&mut st));
            second[lanes.clone()].copy_from_slice(&step_group(&mut st));
            for (row, group) in self.s.iter_mut().zip(&st) {
                row[lanes.clone()].copy_from_slice(group);
            }
        }
        (first, second)
    }

    /// One block of [`BLOCK`] standard normals in single precision, on the instruction-set
    /// path `isa` (inlined into the caller, so it is compiled for the caller's instruction
    /// set): output `k` is `r_k cos theta_k`, output `PAIRS + k` is `r_k sin theta_k`. The
    /// caller widens them where it uses them (no `f64` block stored and read back).
    #[inline(always)]
    pub fn standard_block_f32(&mut self, isa: Isa, out: &mut [f32; BLOCK]) {
        // split the words first, so the f32 work below runs over all PAIRS lanes at once
        // (written in place: returned by value, the arrays were copied once more)
        let (mut lo, mut hi) = ([0u32; PAIRS], [0u32; PAIRS]);
        self.halves(isa, &mut lo, &mut hi);
        let (cos_part, sin_part) = out.split_at_mut(PAIRS);
        if isa == Isa::Baseline {
            // the logarithm's steps over the four SSE2 vectors side by side (on the wider
            // paths, which hold the lanes in one or two vectors, this was slower)
            let cos_part: &mut [f32; PAIRS] = cos_part.try_into().expect("PAIRS outputs");
            let sin_part: &mut [f32; PAIRS] = sin_part.try_into().expect("PAIRS outputs");
            box_muller_lanes(&lo, &hi, cos_part, sin_part);
        } else {
            for k in 0..PAIRS {
                (cos_part[k], sin_part[k]) = box_muller(lo[k], hi[k]);
            }
        }
    }

    /// The 32-bit halves of [`next_two`](Self::next_two)'s words: `lo[half * LANES + l]` and
    /// `hi[..]` from lane `l` of the first (`half` 0) or second step. On the x86-64 baseline
    /// in SSE2 vectors of two lanes ([`halves_sse2`](Self::halves_sse2), the same integer
    /// operations), since LLVM keeps the portable loop scalar there: SSE2 has no 64-bit
    /// rotation.
    #[inline(always)]
    fn halves(&mut self, isa: Isa, lo: &mut [u32; PAIRS], hi: &mut [u32; PAIRS]) {
        #[cfg(target_arch = "x86_64")]
        if isa == Isa::Baseline {
            return self.halves_sse2(lo, hi);
        }
        let _ = isa;
        let (first, second) = self.next_two();
        for (half, words) in [first, second].iter().enumerate() {
            for (l, &word) in words.iter().enumerate() {
                lo[half * LANES + l] = word as u32;
                hi[half * LANES + l] = (word >> 32) as u32;
            }
        }
    }

    /// [`halves`](Self::halves) in SSE2 (part of every x86-64 CPU): each group of two lanes'
    /// state in four vectors, [`step`]'s operations on both lanes at once (a rotation is two
    /// shifts and an or), and the halves split by two shuffles per four words.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    #[allow(unused_unsafe)] // the intrinsics are safe functions since Rust 1.87 (MSRV 1.85)
    fn halves_sse2(&mut self, lo: &mut [u32; PAIRS], hi: &mut [u32; PAIRS]) {
        use std::arch::x86_64::{
            __m128i, _mm_add_epi64, _mm_castps_si128, _mm_castsi128_ps, _mm_loadu_si128,
            _mm_or_si128, _mm_setzero_si128, _mm_shuffle_ps, _mm_slli_epi64, _mm_srli_epi64,
            _mm_storeu_si128, _mm_xor_si128,
        };
        // SAFETY (every block below): SSE2 is in the x86-64 baseline; the unaligned loads
        // and stores touch two in-bounds u64 (four u32) of arrays of LANES (PAIRS) elements.
        let rotl23 = |x| unsafe { _mm_or_si128(_mm_slli_epi64::<23>(x), _mm_srli_epi64::<41>(x)) };
        let rotl45 = |x| unsafe { _mm_or_si128(_mm_slli_epi64::<45>(x), _mm_srli_epi64::<19>(x)) };
        let mut words: [[__m128i; LANES / 2]; 2] = unsafe { [[_mm_setzero_si128(); LANES / 2]; 2] };
        for g in 0..LANES / 2 {
            let at = 2 * g;
            let [mut s0, mut s1, mut s2, mut s3] = self
                .s
                .each_ref()
                .map(|row| unsafe { _mm_loadu_si128(row[at..at + 2].as_ptr().cast()) });
            for step_words in words.iter_mut() {
                unsafe {
                    // out = rotl(s0 + s3, 23) + s0, then the state update of `step`
                    step_words[g] = _mm_add_epi64(rotl23(_mm_add_epi64(s0, s3)), s0);
                    let t = _mm_slli_epi64::<17>(s1);
                    s2 = _mm_xor_si128(s2, s0);
                    s3 = _mm_xor_si128(s3, s1);
                    s1 = _mm_xor_si128(s1, s2);
                    s0 = _mm_xor_si128(s0, s3);
                    s2 = _mm_xor_si128(s2, t);
                }
                s3 = rotl45(s3);
            }
            for (row, v) in self.s.iter_mut().zip([s0, s1, s2, s3]) {
                unsafe { _mm_storeu_si128(row[at..at + 2].as_mut_ptr().cast(), v) };
            }
        }
        for (half, w) in words.iter().enumerate() {
            for j in 0..LANES / 4 {
                let at = half * LANES + 4 * j;
                unsafe {
                    let (a, b) = (_mm_castsi128_ps(w[2 * j]), _mm_castsi128_ps(w[2 * j + 1]));
                    // dwords 0 and 2 of each (the low halves of lanes 4j .. 4j + 3), then 1, 3
                    let l = _mm_castps_si128(_mm_shuffle_ps::<0b10_00_10_00>(a, b));
                    let h = _mm_castps_si128(_mm_shuffle_ps::<0b11_01_11_01>(a, b));
                    _mm_storeu_si128(lo[at..at + 4].as_mut_ptr().cast(), l);
                    _mm_storeu_si128(hi[at..at + 4].as_mut_ptr().cast(), h);
                }
            }
        }
    }

    /// [`standard_block_f32`](Self::standard_block_f32) widened to `f64` (exactly).
    #[inline(always)]
    pub fn standard_block(&mut self, isa: Isa, out: &mut [f64; BLOCK]) {
        let mut z = [0f32; BLOCK];
        self.standard_block_f32(isa, &mut z);
        for (o, &x) in out.iter_mut().zip(&z) {
            *o = f64::from(x);
        }
    }

    /// `out[i] = offset + scale * z_i`, `z_i ~ N(0, 1)` (see the module documentation), on the
    /// instruction-set path `isa`.
    pub fn fill(&mut self, isa: Isa, out: &mut [f64], offset: f64, scale: f64) {
        isa.run(Fill {
            isa,
            stream: self,
            out,
            offset,
            scale,
        })
    }
}

/// Operands of one [`NormalStream::fill`].
struct Fill<'a> {
    isa: Isa,
    stream: &'a mut NormalStream,
    out: &'a mut [f64],
    offset: f64,
    scale: f64,
}

impl Kernel for Fill<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let (out, offset, scale) = (self.out, self.offset, self.scale);
        let mut local = self.stream.clone();
        let mut chunks = out.chunks_exact_mut(BLOCK);
        let mut buf = [0.0; BLOCK];
        for c in &mut chunks {
            local.standard_block(self.isa, &mut buf);
            for (o, z) in c.iter_mut().zip(&buf) {
                *o = offset + scale * z;
            }
        }
        let rest = chunks.into_remainder();
        if !rest.is_empty() {
            local.standard_block(self.isa, &mut buf);
            for (o, z) in rest.iter_mut().zip(&buf) {
                *o = offset + scale * z;
            }
        }
        *self.stream = local;
    }
}

/// The uniforms of one word (`lo`, `hi`: its low and high 32 bits): `u1` in `[2^-32, 1]`
/// from `lo`, `4 u2` in `[0, 4)` (exact) from the top 24 bits of `hi`.
#[inline(always)]
fn uniforms(lo: u32, hi: u32) -> (f32, f32) {
    const TWO_M31: f32 = 1.0 / 2_147_483_648.0;
    const TWO_M22: f32 = 1.0 / 4_194_304.0;
    // u1 = ((lo >> 1) + 1/2) 2^-31 ((lo >> 1) < 2^31 fits an i32)
    let u1 = ((lo >> 1) as i32 as f32 + 0.5) * TWO_M31;
    // 4 u2 = b 2^-22, b = hi >> 8
    let t = (hi >> 8) as i32 as f32 * TWO_M22;
    (u1, t)
}

/// Box-Muller pair from one 64-bit word (`lo`, `hi`: its halves): `(r cos theta, r sin theta)`.
///
/// The quadrant's swap and signs come from the integer bits of `q`, as masks (no comparisons
/// or selects: SSE2 has no blend, so each select costs three operations): `theta = q pi / 2 +
/// x` gives `cos theta = (cos x, -sin x, -cos x, sin x)` and `sin theta = (sin x, cos x,
/// -sin x, -cos x)` for `q mod 4 = 0, 1, 2, 3`, i.e. swap when `q` is odd, negate the cosine
/// when `q mod 4` is 1 or 2 (bit 0 xor bit 1), the sine when it is 2 or 3 (bit 1). A negation
/// is a flip of the sign bit, so the bits are those of `-x`.
#[inline(always)]
fn box_muller(lo: u32, hi: u32) -> (f32, f32) {
    let (mut c, mut s) = ([0.0], [0.0]);
    box_muller_lanes(&[lo], &[hi], &mut c, &mut s);
    (c[0], s[0])
}

/// [`box_muller`] of `L` words at once (`cos_out[k]`, `sin_out[k]` from `lo[k]`, `hi[k]`), the
/// logarithm's steps over all the lanes side by side ([`ln_unit_lanes`]): the same operations
/// per lane, so the same bits, with the polynomial chains of several SSE2 vectors interleaved
/// (one at a time left the four-lane path waiting).
#[inline(always)]
fn box_muller_lanes<const L: usize>(
    lo: &[u32; L],
    hi: &[u32; L],
    cos_out: &mut [f32; L],
    sin_out: &mut [f32; L],
) {
    const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23: round to nearest
    let (mut u1, mut t) = ([0f32; L], [0f32; L]);
    for k in 0..L {
        (u1[k], t[k]) = uniforms(lo[k], hi[k]);
    }
    let ln_u1 = ln_unit_lanes(u1);
    for k in 0..L {
        // r = sqrt(-2 ln u1)
        let r = (-2.0 * ln_u1[k]).sqrt();
        // quadrant q = round(t) in {0, .., 4}, x = (t - q) pi / 2 in [-pi/4, pi/4] (t - q
        // exact); t + MAGIC holds q in its low mantissa bits (its unit in the last place is 1)
        let shifted = t[k] + MAGIC;
        let q = shifted - MAGIC;
        let q_bits = shifted.to_bits();
        let x = (t[k] - q) * std::f32::consts::FRAC_PI_2;
        let (s, c) = sin_cos_kernel(x);
        // swap (cos, sin) when q is odd: all-ones mask from bit 0
        let odd = ((q_bits << 31) as i32 >> 31) as u32;
        let swap = (c.to_bits() ^ s.to_bits()) & odd;
        let (cq, sq) = (c.to_bits() ^ swap, s.to_bits() ^ swap);
        // sign bits: cosine negated for q mod 4 in {1, 2}, sine for q mod 4 in {2, 3}
        let neg_c = (q_bits ^ (q_bits >> 1)) << 31;
        let neg_s = (q_bits >> 1) << 31;
        cos_out[k] = r * f32::from_bits(cq ^ neg_c);
        sin_out[k] = r * f32::from_bits(sq ^ neg_s);
    }
}

/// `ln x` for normal `x` in `(0, 1]` (Cephes `logf`, ~1 ulp; no division):
/// `x = 2^e m`, `m` in `[sqrt(1/2), sqrt(2))`, `ln x = e ln 2 + ln(1 + f)`, `f = m - 1`,
/// `ln(1 + f) = f - f^2/2 + f^3 P(f)`, `ln 2` split in two for accuracy.
///
/// `m` and `e` without a comparison or select: subtracting the bits of `sqrt(1/2)` from those
/// of `x` borrows from the exponent exactly when the mantissa is below `sqrt 2`'s, so the
/// difference shifted right by 23 is `e` and its mantissa field plus `sqrt(1/2)`'s bits is
/// `m` (`1.M`, or `1.M / 2` with `e` one up): the values of halving `m >= sqrt 2` and
/// bumping `e`, exactly.
#[cfg(test)]
fn ln_unit(x: f32) -> f32 {
    ln_unit_lanes([x])[0]
}

/// Cephes' `logf` polynomial: its coefficients after the first (7.037_683_629_2e-2), signs
/// included (`p f - c` is `p f + (-c)` exactly).
#[allow(clippy::excessive_precision)] // Cephes' decimal literals, kept verbatim
const LN_P: [f32; 8] = [
    -1.151_461_031_0e-1,
    1.167_699_874_0e-1,
    -1.242_014_084_6e-1,
    1.424_932_278_7e-1,
    -1.666_805_766_5e-1,
    2.000_071_476_5e-1,
    -2.499_999_399_3e-1,
    3.333_333_117_4e-1,
];

/// [`ln_unit`] of `L` values, each step over all the lanes before the next (the same
/// operations per lane, so the same bits).
#[inline(always)]
#[allow(clippy::excessive_precision)] // Cephes' decimal literals, kept verbatim
fn ln_unit_lanes<const L: usize>(x: [f32; L]) -> [f32; L] {
    // (sqrt 2 as f32) / 2
    const SQRT_HALF_BITS: u32 = 0x3f35_04f3;
    const P: [f32; 8] = LN_P;
    let (mut f, mut e) = ([0f32; L], [0f32; L]);
    for k in 0..L {
        let t = x[k].to_bits().wrapping_sub(SQRT_HALF_BITS);
        let m = f32::from_bits((t & 0x007f_ffff).wrapping_add(SQRT_HALF_BITS));
        // (arithmetic shift: the difference is negative for x < sqrt(1/2))
        e[k] = ((t as i32) >> 23) as f32;
        f[k] = m - 1.0;
    }
    let z = f.map(|v| v * v);
    let mut p = [7.037_683_629_2e-2f32; L];
    for c in P {
        for k in 0..L {
            p[k] = p[k] * f[k] + c;
        }
    }
    let mut out = [0f32; L];
    for k in 0..L {
        let mut y = f[k] * z[k] * p[k];
        // ln 2 = 0.693359375 - 2.12194440e-4 (the first part exact in a few bits)
        y += -2.121_944_4e-4 * e[k];
        y += -0.5 * z[k];
        out[k] = (f[k] + y) + 0.693_359_375 * e[k];
    }
    out
}

/// `(sin x, cos x)` for `|x| <= pi/4` (Cephes `sinf` / `cosf` kernels, ~1 ulp).
#[inline(always)]
#[allow(clippy::excessive_precision)] // Cephes' decimal literals, kept verbatim
fn sin_cos_kernel(x: f32) -> (f32, f32) {
    let z = x * x;
    // sin x = x + x z (S1 + z (S2 + z S3))
    let sin =
        x + x * z * (-1.666_665_461_1e-1 + z * (8.332_160_873_6e-3 + z * -1.951_529_589_1e-4));
    // cos x = 1 - z/2 + z^2 (C1 + z (C2 + z C3))
    let cos = 1.0 - 0.5 * z
        + z * z
            * (4.166_664_568_298_827e-2
                + z * (-1.388_731_625_493_765e-3 + z * 2.443_315_711_809_948e-5));
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Standard normal CDF, `Phi(x) = 0.5 erfc(-x / sqrt 2)`.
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
            let (s, c) = sin_cos_kernel(x as f32);
            let xf = f64::from(x as f32);
            worst_sc = worst_sc
                .max((f64::from(s) - xf.sin()).abs())
                .max((f64::from(c) - xf.cos()).abs());
        }
        assert!(worst_sc < 2e-7, "sin/cos error {worst_sc}");
        let mut worst_ln: f64 = 0.0;
        for i in 1..=100_000 {
            // log-spaced over [2^-32, 1]
            let x = (2f64.powf(-32.0 * (i as f64 / 1e5))) as f32;
            let exact = f64::from(x).ln();
            let err = (f64::from(ln_unit(x)) - exact).abs() / exact.abs().max(1e-3);
            worst_ln = worst_ln.max(err);
        }
        assert!(worst_ln < 4e-7, "ln error {worst_ln}");
        // the whole transform against the f64 libm Box-Muller map of the same uniforms
        let mut g = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut worst: f64 = 0.0;
        for _ in 0..100_000 {
            let word = g.next_u64();
            let (lo, hi) = (word as u32, (word >> 32) as u32);
            let (c, s) = box_muller(lo, hi);
            let (u1, t) = uniforms(lo, hi);
            let r = (-2.0 * f64::from(u1).ln()).sqrt();
            let th = std::f64::consts::FRAC_PI_2 * f64::from(t);
            let (ec, es) = (r * th.cos(), r * th.sin());
            worst = worst.max((f64::from(c) - ec).abs() / r.max(1e-30));
            worst = worst.max((f64::from(s) - es).abs() / r.max(1e-30));
        }
        assert!(worst < 2e-6, "transform error {worst}");
        // edge words: u1 = 1 (r = 0), smallest u1, quadrant boundaries
        for &word in &[0u64, u64::MAX, 1 << 63, 3 << 62, 0xffff_ffff, 1 << 32] {
            let (c, s) = box_muller(word as u32, (word >> 32) as u32);
            assert!(c.is_finite() && s.is_finite());
            assert!(c.hypot(s) <= 6.67, "|z| {}", c.hypot(s));
        }
        let (c, s) = box_muller(0, 0);
        assert!((f64::from(c.hypot(s)) - (64.0 * 2f64.ln()).sqrt()).abs() < 1e-5);
    }

    /// `box_muller` and `ln_unit` as they were written before the integer quadrant and
    /// exponent tricks (comparisons and selects): the reference for their bits.
    #[allow(clippy::excessive_precision)]
    fn box_muller_by_selects(lo: u32, hi: u32) -> (f32, f32) {
        const MAGIC: f32 = 12_582_912.0;
        let ln = |x: f32| {
            let bits = x.to_bits();
            let mut m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
            let mut e = ((bits >> 23) as i32 - 127) as f32;
            let big = m >= std::f32::consts::SQRT_2;
            m = if big { 0.5 * m } else { m };
            e = if big { e + 1.0 } else { e };
            let f = m - 1.0;
            let z = f * f;
            let mut p = 7.037_683_629_2e-2;
            for c in LN_P {
                p = p * f + c;
            }
            let mut y = f * z * p;
            y += -2.121_944_4e-4 * e;
            y += -0.5 * z;
            (f + y) + 0.693_359_375 * e
        };
        let (u1, t) = uniforms(lo, hi);
        let r = (-2.0 * ln(u1)).sqrt();
        let q = (t + MAGIC) - MAGIC;
        let x = (t - q) * std::f32::consts::FRAC_PI_2;
        let (s, c) = sin_cos_kernel(x);
        let odd = q == 1.0 || q == 3.0;
        let (cq, sq) = if odd { (s, c) } else { (c, s) };
        let neg_c = q == 1.0 || q == 2.0;
        let neg_s = q == 2.0 || q == 3.0;
        let cos_t = if neg_c { -cq } else { cq };
        let sin_t = if neg_s { -sq } else { sq };
        (r * cos_t, r * sin_t)
    }

    #[test]
    fn box_muller_gives_the_bits_of_the_select_form() {
        let mut g = Xoshiro256PlusPlus::seed_from_u64(17);
        let edges = [
            0u64,
            u64::MAX,
            1 << 63,
            3 << 62,
            0xffff_ffff,
            1 << 32,
            0x8000_0000,
        ];
        // the quadrant boundaries: 4 u2 = b 2^-22 at k/2 +- one step, every k
        let quadrant_edges = (0..8u64).flat_map(|k| {
            let b = k << 21;
            [b.saturating_sub(1), b, b + 1].map(|b| ((b & 0xff_ffff) << 40) | 0x1234_5678)
        });
        let random = (0..300_000).map(|_| g.next_u64());
        for word in edges.into_iter().chain(quadrant_edges).chain(random) {
            let (lo, hi) = (word as u32, (word >> 32) as u32);
            let (a, b) = (box_muller(lo, hi), box_muller_by_selects(lo, hi));
            assert_eq!(
                (a.0.to_bits(), a.1.to_bits()),
                (b.0.to_bits(), b.1.to_bits()),
                "{word:#x}"
            );
        }
    }

    #[test]
    fn every_path_gives_the_generator_words() {
        // the baseline's SSE2 halves (x86-64) against the portable words, block after block
        let (mut a, mut b) = (NormalStream::new(23), NormalStream::new(23));
        for _ in 0..500 {
            let (first, second) = a.next_two();
            let (mut lo, mut hi) = ([0u32; PAIRS], [0u32; PAIRS]);
            b.halves(Isa::Baseline, &mut lo, &mut hi);
            for (half, words) in [first, second].iter().enumerate() {
                for (l, &word) in words.iter().enumerate() {
                    assert_eq!(lo[half * LANES + l], word as u32);
                    assert_eq!(hi[half * LANES + l], (word >> 32) as u32);
                }
            }
            assert_eq!(a, b);
        }
    }

    #[test]
    fn draws_are_standard_normal() {
        let n = 100_000;
        let mut g = NormalStream::new(42);
        let mut z = vec![0.0; n];
        g.fill(Isa::best(), &mut z, 0.0, 1.0);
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
            .map(|b| (0..PAIRS).map(|k| b[k] * b[PAIRS + k]).sum::<f64>())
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
            a.fill(Isa::best(), &mut x, 1.0, 2.0);
            b.fill(Isa::Baseline, &mut y, 1.0, 2.0);
            c.fill(Isa::best(), &mut w, 1.0, 2.0);
            assert_eq!(x, y);
            assert_ne!(x, w);
        }
        // partial blocks consume whole blocks
        let mut p = NormalStream::new(9);
        let mut q = NormalStream::new(9);
        let mut short = vec![0.0; 5];
        let mut full = vec![0.0; BLOCK];
        p.fill(Isa::best(), &mut short, 0.0, 1.0);
        q.fill(Isa::best(), &mut full, 0.0, 1.0);
        assert_eq!(short[..], full[..5]);
        assert_eq!(p, q);
        // every instruction-set path this CPU has gives the baseline's bits
        let mut r = NormalStream::new(11);
        let mut u = vec![0.0; 100];
        r.fill(Isa::Baseline, &mut u, 0.5, 0.1);
        for isa in Isa::available() {
            let mut s = NormalStream::new(11);
            let mut v = vec![0.0; 100];
            s.fill(isa, &mut v, 0.5, 0.1);
            assert_eq!(u, v, "{isa}");
            assert_eq!(r, s, "{isa}");
        }
        // lanes are distinct streams
        let mut t = NormalStream::new(1);
        let (first, _) = t.next_two();
        for i in 0..LANES {
            for j in 0..i {
                assert_ne!(first[i], first[j]);
            }
        }
    }
}
