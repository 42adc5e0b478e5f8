//! Constant-velocity motion model (prediction step).

use super::normal::{NormalStream, BLOCK};
use crate::isa::{Isa, Kernel};
use crate::{check_len, check_non_negative, CoreResult};

/// Process-noise standard deviation over `dt_s`: `sigma sqrt(dt / ref_dt)` (the per-step
/// values are quoted at `ref_dt`).
#[inline]
pub fn scaled_process_std(std_per_ref_step: f64, dt_s: f64, ref_dt_s: f64) -> f64 {
    std_per_ref_step * (dt_s / ref_dt_s).sqrt()
}

/// Checks `d`, `v`, `eps_d`, `eps_v` have one length and `dt_s` is finite and >= 0.
pub fn check_predict_args(
    d: &[f64],
    v: &[f64],
    dt_s: f64,
    eps_d: &[f64],
    eps_v: &[f64],
) -> CoreResult<()> {
    check_len("v", d.len(), v.len())?;
    check_len("eps_d", d.len(), eps_d.len())?;
    check_len("eps_v", d.len(), eps_v.len())?;
    check_non_negative("dt_s", dt_s)?;
    Ok(())
}

/// Constant-velocity prediction with already-scaled noise, in place:
/// `d += v dt + e_d`, `v += e_v` (the position uses the velocity before its update).
pub fn predict(
    d: &mut [f64],
    v: &mut [f64],
    dt_s: f64,
    eps_d: &[f64],
    eps_v: &[f64],
) -> CoreResult<()> {
    check_predict_args(d, v, dt_s, eps_d, eps_v)?;
    for (((d, v), ed), ev) in d.iter_mut().zip(v.iter_mut()).zip(eps_d).zip(eps_v) {
        // d_i = d_{i-1} + v_{i-1} dt + e_d ; v_i = v_{i-1} + e_v
        *d += *v * dt_s + ed;
        *v += ev;
    }
    Ok(())
}

/// Absolute-offset diffusion, in place: `d += delta`, `prev_d[c] += delta` for every slot `c`
/// (`prev_d` slot-major `[slot][particle]`; NaN stays NaN). The increments `d - prev_d[c]`, and
/// so the phase likelihood, are unchanged; only the range term sees the shift.
pub fn diffuse_offset(d: &mut [f64], prev_d: &mut [f64], delta: &[f64]) -> CoreResult<()> {
    check_len("delta", d.len(), delta.len())?;
    let n = d.len();
    if n == 0 || prev_d.len() % n != 0 {
        return check_len("prev_d", n, prev_d.len());
    }
    for (x, dx) in d.iter_mut().zip(delta) {
        // d_i <- d_i + delta_i
        *x += dx;
    }
    for row in prev_d.chunks_exact_mut(n) {
        for (x, dx) in row.iter_mut().zip(delta) {
            // prev_d_i <- prev_d_i + delta_i (NaN + delta = NaN)
            *x += dx;
        }
    }
    Ok(())
}

/// Process-noise standard deviations of one prediction, already scaled to its time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepNoise {
    /// Of the position, m.
    pub d_m: f64,
    /// Of the velocity, m/s.
    pub v_mps: f64,
    /// Of the absolute-offset diffusion, m (0: none).
    pub offset_m: f64,
}

/// The observable state: `d` in `[d_min_m, d_max_m]`, `|v| <= v_max_mps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateBounds {
    pub d_min_m: f64,
    pub d_max_m: f64,
    pub v_max_mps: f64,
}

/// Clamps `d` and `v` into `bounds` (a particle pushed past a bound waits there for the
/// measurements). Selects, not `f64::clamp` (no panic on crossed or NaN bounds: a NaN bound or
/// an upper bound below the lower one changes nothing) and not max/min (their NaN rules cost
/// blends).
#[inline(always)]
pub(crate) fn clamp_state(d: &mut [f64], v: &mut [f64], bounds: StateBounds) {
    let (lo, hi, vm) = clamp_limits(bounds);
    for x in d.iter_mut() {
        *x = clamp_one(*x, lo, hi);
    }
    for u in v.iter_mut() {
        *u = clamp_one(*u, -vm, vm);
    }
}

/// `(lo, hi, v_max)` of [`clamp_state`]: a NaN upper bound, or one below the lower bound,
/// clamps nothing: +inf (decided once, not per particle).
#[inline(always)]
fn clamp_limits(bounds: StateBounds) -> (f64, f64, f64) {
    let lo = bounds.d_min_m;
    let hi = if bounds.d_max_m >= lo {
        bounds.d_max_m
    } else {
        f64::INFINITY
    };
    (lo, hi, bounds.v_max_mps)
}

/// `x` raised to `lo`, then lowered to `hi` (selects: NaN bounds change nothing).
#[inline(always)]
fn clamp_one(x: f64, lo: f64, hi: f64) -> f64 {
    let y = if x < lo { lo } else { x };
    if y > hi {
        hi
    } else {
        y
    }
}

/// [`predict`] and then, with `noise.offset_m > 0`, [`diffuse_offset`], drawing the noise
/// from `normals` block by block instead of reading it from arrays: for each block of
/// [`BLOCK`] particles, one block of draws for `e_d`, one for `e_v`, then one for `delta`
/// (`e = sigma z`). The arithmetic is that of the two array functions, so the result is
/// bit-identical to them given the same draws; one pass, no noise arrays, no allocation.
/// Runs on the instruction-set path `isa`.
pub fn predict_drawing(
    isa: Isa,
    normals: &mut NormalStream,
    d: &mut [f64],
    v: &mut [f64],
    prev_d: &mut [f64],
    dt_s: f64,
    noise: StepNoise,
) -> CoreResult<()> {
    predict_drawing_within(isa, normals, d, v, prev_d, dt_s, noise, None)
}

/// [`predict_drawing`] and then [`clamp_state`] into `bounds` (none: no clamp), in the same
/// pass block by block (the same bits as the separate passes: the clamp is elementwise).
#[allow(clippy::too_many_arguments)]
pub fn predict_drawing_within(
    isa: Isa,
    normals: &mut NormalStream,
    d: &mut [f64],
    v: &mut [f64],
    prev_d: &mut [f64],
    dt_s: f64,
    noise: StepNoise,
    bounds: Option<StateBounds>,
) -> CoreResult<()> {
    check_len("v", d.len(), v.len())?;
    check_non_negative("dt_s", dt_s)?;
    let n = d.len();
    if n == 0 || prev_d.len() % n != 0 {
        return check_len("prev_d", n, prev_d.len());
    }
    isa.run(Drawing {
        isa,
        normals,
        d,
        v,
        prev_d,
        dt_s,
        noise,
        bounds,
    });
    Ok(())
}

/// Operands of one [`predict_drawing`] (lengths checked).
struct Drawing<'a> {
    isa: Isa,
    normals: &'a mut NormalStream,
    d: &'a mut [f64],
    v: &'a mut [f64],
    prev_d: &'a mut [f64],
    dt_s: f64,
    noise: StepNoise,
    bounds: Option<StateBounds>,
}

impl Kernel for Drawing<'_> {
    type Output = ();

    /// The loop of [`predict_drawing_within`], monomorphised on whether there is an offset
    /// diffusion and a clamp (so that the per-particle pass has no test of either).
    #[inline(always)]
    fn run(self) {
        match (self.noise.offset_m > 0.0, self.bounds) {
            (false, None) => self.blocks::<false, false>(NO_BOUNDS),
            (true, None) => self.blocks::<true, false>(NO_BOUNDS),
            (false, Some(b)) => self.blocks::<false, true>(b),
            (true, Some(b)) => self.blocks::<true, true>(b),
        }
    }
}

/// A placeholder for the loops without a clamp (never read by them).
const NO_BOUNDS: StateBounds = StateBounds {
    d_min_m: f64::NEG_INFINITY,
    d_max_m: f64::INFINITY,
    v_max_mps: f64::INFINITY,
};

impl Drawing<'_> {
    /// Block by block: the draws of `e_d`, `e_v` (and `delta` with `DIFFUSE`), then one pass
    /// over the block's particles doing, per particle, what the separate passes did (the
    /// prediction, `d += delta`, the clamp with `CLAMP`): the same operations in the same
    /// order per particle, so the same bits, with each `d` and `v` loaded and stored once;
    /// then `prev_d[c] += delta` per slot.
    #[inline(always)]
    fn blocks<const DIFFUSE: bool, const CLAMP: bool>(self, bounds: StateBounds) {
        let (d, v, noise, dt_s) = (&mut *self.d, &mut *self.v, self.noise, self.dt_s);
        let n = d.len();
        let (lo, hi, vm) = clamp_limits(bounds);
        // the generator state in a local, so it stays in registers
        let mut g = self.normals.clone();
        // the draws stay single precision until used: `e = sigma f64(z)`
        let (mut zd, mut zv, mut zo) = ([0f32; BLOCK], [0f32; BLOCK], [0f32; BLOCK]);
        let mut delta = [0.0; BLOCK];
        let mut start = 0;
        while start < n {
            let end = (start + BLOCK).min(n);
            let (db, vb) = (&mut d[start..end], &mut v[start..end]);
            g.standard_block_f32(self.isa, &mut zd);
            g.standard_block_f32(self.isa, &mut zv);
            if DIFFUSE {
                g.standard_block_f32(self.isa, &mut zo);
                for (e, z) in delta.iter_mut().zip(&zo) {
                    *e = f64::from(*z) * noise.offset_m;
                }
            }
            let draws = zd.iter().zip(&zv).zip(&delta);
            for ((x, u), ((a, b), e)) in db.iter_mut().zip(vb.iter_mut()).zip(draws) {
                // d_i = d_{i-1} + v_{i-1} dt + e_d ; v_i = v_{i-1} + e_v
                let mut xi = *x + (*u * dt_s + noise.d_m * f64::from(*a));
                let mut ui = *u + noise.v_mps * f64::from(*b);
                if DIFFUSE {
                    // d += delta
                    xi += e;
                }
                if CLAMP {
                    (xi, ui) = (clamp_one(xi, lo, hi), clamp_one(ui, -vm, vm));
                }
                (*x, *u) = (xi, ui);
            }
            if DIFFUSE {
                // prev_d[c] += delta for every slot (NaN + delta = NaN)
                for row in self.prev_d.chunks_exact_mut(n) {
                    for (x, z) in row[start..end].iter_mut().zip(&delta) {
                        *x += z;
                    }
                }
            }
            start = end;
        }
        *self.normals = g;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_velocity_step() {
        let mut d = vec![1.0, 2.0];
        let mut v = vec![0.5, -1.0];
        predict(&mut d, &mut v, 0.1, &[0.0, 0.01], &[0.2, 0.0]).unwrap();
        assert!((d[0] - 1.05).abs() < 1e-15);
        assert!((d[1] - (2.0 - 0.1 + 0.01)).abs() < 1e-15);
        assert_eq!(v, vec![0.7, -1.0]);
        assert!(predict(&mut d, &mut v, -1.0, &[0.0; 2], &[0.0; 2]).is_err());
        assert!(predict(&mut d, &mut v, 0.1, &[0.0; 3], &[0.0; 2]).is_err());
        assert!((scaled_process_std(0.06, 0.032, 0.008) - 0.12).abs() < 1e-15);
    }

    #[test]
    fn drawing_prediction_equals_the_array_functions() {
        let n = 2 * BLOCK + 5;
        let noise = StepNoise {
            d_m: 0.0012,
            v_mps: 0.06,
            offset_m: 0.003,
        };
        for offset_m in [noise.offset_m, 0.0] {
            let noise = StepNoise { offset_m, ..noise };
            let d0: Vec<f64> = (0..n).map(|i| 1.0 + 0.01 * i as f64).collect();
            let v0: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64).sin()).collect();
            let mut prev0: Vec<f64> = d0.iter().chain(&d0).map(|x| x - 0.002).collect();
            prev0[3] = f64::NAN;
            // the same draws, in the documented order, through the array functions
            let mut g = NormalStream::new(5);
            let (mut ed, mut ev, mut eo) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let mut z = [0.0; BLOCK];
            for b in 0..n.div_ceil(BLOCK) {
                let r = b * BLOCK..((b + 1) * BLOCK).min(n);
                for (e, s) in [(&mut ed, noise.d_m), (&mut ev, noise.v_mps)] {
                    g.standard_block(Isa::best(), &mut z);
                    for (x, zk) in e[r.clone()].iter_mut().zip(&z) {
                        *x = s * zk;
                    }
                }
                if offset_m > 0.0 {
                    g.standard_block(Isa::best(), &mut z);
                    for (x, zk) in eo[r.clone()].iter_mut().zip(&z) {
                        *x = offset_m * zk;
                    }
                }
            }
            let (mut d1, mut v1, mut p1) = (d0.clone(), v0.clone(), prev0.clone());
            predict(&mut d1, &mut v1, 0.008, &ed, &ev).unwrap();
            if offset_m > 0.0 {
                diffuse_offset(&mut d1, &mut p1, &eo).unwrap();
            }
            // on every instruction-set path this CPU has: the same bits
            for isa in Isa::available() {
                let (mut d2, mut v2, mut p2) = (d0.clone(), v0.clone(), prev0.clone());
                let mut h = NormalStream::new(5);
                predict_drawing(isa, &mut h, &mut d2, &mut v2, &mut p2, 0.008, noise).unwrap();
                assert_eq!(d1, d2, "{isa}");
                assert_eq!(v1, v2, "{isa}");
                assert!(p1.iter().zip(&p2).all(|(a, b)| a.to_bits() == b.to_bits()));
                assert_eq!(g, h, "same number of draws");
            }
        }
        let mut g = NormalStream::new(1);
        let (mut d, mut v, mut p) = (vec![0.0; 3], vec![0.0; 3], vec![0.0; 6]);
        let isa = Isa::best();
        assert!(predict_drawing(isa, &mut g, &mut d, &mut v[..2], &mut p, 0.01, noise).is_err());
        assert!(predict_drawing(isa, &mut g, &mut d, &mut v, &mut p[..5], 0.01, noise).is_err());
        assert!(predict_drawing(isa, &mut g, &mut d, &mut v, &mut p, -0.01, noise).is_err());
    }

    #[test]
    fn clamp_gives_the_bits_of_the_per_particle_test() {
        // the clamp as written before the upper bound was settled once per call
        let reference = |x: f64, lo: f64, hi: f64| {
            let y = if x < lo { lo } else { x };
            if y > hi && hi >= lo {
                hi
            } else {
                y
            }
        };
        let xs = [
            -1.0,
            0.0,
            -0.0,
            0.5,
            1.0,
            2.0,
            3.0,
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
        ];
        let bounds = [
            (0.5, 2.0),
            (2.0, 0.5),
            (f64::NAN, 2.0),
            (0.5, f64::NAN),
            (1.0, 1.0),
        ];
        for (lo, hi) in bounds {
            let mut d = xs.to_vec();
            let mut v = vec![0.0; xs.len()];
            let b = StateBounds {
                d_min_m: lo,
                d_max_m: hi,
                v_max_mps: 1.0,
            };
            clamp_state(&mut d, &mut v, b);
            for (&x, &got) in xs.iter().zip(&d) {
                let want = reference(x, lo, hi);
                assert!(
                    got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                    "x {x} in [{lo}, {hi}]: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn offset_diffusion_keeps_increments() {
        let mut d = vec![1.0, 2.0];
        let mut prev = vec![0.9, f64::NAN, 1.5, 2.1];
        diffuse_offset(&mut d, &mut prev, &[0.25, -0.125]).unwrap();
        assert_eq!(d, vec![1.25, 1.875]);
        assert_eq!(prev[0], 1.15);
        assert!(prev[1].is_nan());
        assert_eq!(prev[2], 1.75);
        assert_eq!(prev[3], 1.975);
        assert!(diffuse_offset(&mut d, &mut prev, &[0.0]).is_err());
        assert!(diffuse_offset(&mut d, &mut prev[..3], &[0.0, 0.0]).is_err());
    }
}
