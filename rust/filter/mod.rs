//! Stage D: particle filter over distance and velocity with per-channel phase memory.
//!
//! Composes the separate pieces: [`motion`] (constant-velocity prediction), [`likelihood`]
//! (range and wrapped-phase log-likelihoods), [`weights`] (log-sum-exp normalisation, ESS) and
//! [`resample`] (systematic resampling). All buffers are allocated in
//! [`ParticleFilter::new`]; `initialize`, `predict`, `update` and `resample` do not allocate.
//!
//! Reproducibility: the same seed and the same call sequence give bit-identical particles on
//! the same build and machine. The initial cloud and the resampling uniforms come from a
//! Xoshiro256++ seeded with `seed_from_u64(seed)` (the initial normals from
//! `rand_distr::StandardNormal`, so a change of that crate's algorithm would change them); the
//! prediction's normals from [`normal::NormalStream`], a vectorised bulk generator of its own.
//!
//! Speed: the hot loops are portable Rust that LLVM vectorises on any target (fixed-width
//! lanes, selects instead of branches); each is a [`Kernel`] run by [`Isa::run`] on the
//! instruction-set path chosen when the filter is built (rust/isa.rs: AVX-512F, AVX2 or the
//! baseline, the same operations in the same order on every path, so the same bits).

pub mod likelihood;
pub mod motion;
pub mod normal;
pub mod resample;
pub mod weights;

use crate::geometry::Geometry;
use crate::isa::{Isa, Kernel};
use crate::{check_finite, check_non_negative, check_positive, CoreError, CoreResult};
use likelihood::{range_code, PhaseLikelihood, RangeKind, RangeMixture, RangeNoise};
pub use motion::StateBounds;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Filter parameters. `Default` is the extended filter of docs/architecture.md (Student-t range
/// term, offset diffusion); [`FilterParams::paper`] is the paper's Table II.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterParams {
    /// Coarse-range measurement noise, m.
    pub range_std_m: f64,
    /// Phase-change measurement noise, rad.
    pub phase_std_rad: f64,
    /// Position process noise per reference step, m.
    pub process_std_m: f64,
    /// Velocity process noise per reference step, m/s.
    pub process_std_mps: f64,
    /// Initial position spread, m.
    pub init_std_m: f64,
    /// Initial velocity spread, m/s.
    pub init_std_mps: f64,
    /// Resample when `ESS < ess_threshold * N`.
    pub ess_threshold: f64,
    /// Time step the process noise is quoted at, s.
    pub process_noise_ref_dt_s: f64,
    /// Student-t degrees of freedom `nu` of the range likelihood (0: Gaussian, the paper).
    pub range_dof: f64,
    /// Absolute-offset random walk per reference step, m, added to `d` and every `prev_d`
    /// (0: none, the paper).
    pub offset_std_m: f64,
}

impl Default for FilterParams {
    fn default() -> Self {
        Self {
            range_std_m: 0.07,
            phase_std_rad: 0.04,
            process_std_m: 0.0012,
            process_std_mps: 0.06,
            init_std_m: 0.2,
            init_std_mps: 0.05,
            ess_threshold: 0.5,
            process_noise_ref_dt_s: 0.008,
            range_dof: 3.0,
            offset_std_m: 0.003,
        }
    }
}

impl FilterParams {
    /// The paper's Table II: Gaussian range term, no offset diffusion.
    pub fn paper() -> Self {
        Self {
            range_dof: 0.0,
            offset_std_m: 0.0,
            ..Self::default()
        }
    }

    /// Checks every parameter's domain.
    pub fn validate(&self) -> CoreResult<()> {
        check_positive("range_std_m", self.range_std_m)?;
        check_positive("phase_std_rad", self.phase_std_rad)?;
        check_non_negative("process_std_m", self.process_std_m)?;
        check_non_negative("process_std_mps", self.process_std_mps)?;
        check_non_negative("init_std_m", self.init_std_m)?;
        check_non_negative("init_std_mps", self.init_std_mps)?;
        if !(0.0..=1.0).contains(&self.ess_threshold) {
            return Err(CoreError::invalid(
                "ess_threshold",
                "a fraction in [0, 1]",
                self.ess_threshold,
            ));
        }
        check_positive("process_noise_ref_dt_s", self.process_noise_ref_dt_s)?;
        likelihood::check_dof(self.range_dof)?;
        check_non_negative("offset_std_m", self.offset_std_m)?;
        Ok(())
    }
}

/// Outlier components of one update (see [`ParticleFilter::update_robust`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outliers {
    /// `eps`: weight of the uniform range outlier term, in [0, 1).
    pub range_weight: f64,
    /// `u`: its density, 1/m (one over the span of observable distances).
    pub range_density_per_m: f64,
    /// `p_in`: probability that the phase belongs to the tracked reflection, in (0, 1].
    pub phase_inlier_probability: f64,
}

impl Outliers {
    /// No outlier components (the paper).
    pub const NONE: Outliers = Outliers {
        range_weight: 0.0,
        range_density_per_m: 1.0,
        phase_inlier_probability: 1.0,
    };
}

/// Weighted posterior summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// `sum w d`, m.
    pub mean_d_m: f64,
    /// `sum w v`, m/s.
    pub mean_v_mps: f64,
    /// `sqrt(sum w (d - mean_d)^2)`, m.
    pub std_d_m: f64,
}

impl Estimate {
    const NAN: Estimate = Estimate {
        mean_d_m: f64::NAN,
        mean_v_mps: f64::NAN,
        std_d_m: f64::NAN,
    };
}

/// Particle filter with state `(d, v, prev_d[slot])` per particle and log weights.
#[derive(Debug, Clone)]
pub struct ParticleFilter {
    n: usize,
    params: FilterParams,
    range_noise: RangeNoise,
    geometry: Geometry,
    wavelengths_m: Vec<f64>,
    d_m: Vec<f64>,
    v_mps: Vec<f64>,
    /// Slot-major `[slot][particle]`: distance at this slot's previous update (NaN: none).
    prev_d_m: Vec<f64>,
    /// Cached `L(prev_d)`, same layout (saves one sqrt per particle per update); stale when
    /// the offset diffusion moves `prev_d` (then the update recomputes `L(prev_d)`).
    prev_path_m: Vec<f64>,
    log_w: Vec<f64>,
    w: Vec<f64>,
    ess: f64,
    initialized: bool,
    /// instruction-set path of the hot loops, chosen at construction (rust/isa.rs)
    isa: Isa,
    rng: Xoshiro256PlusPlus,
    /// bulk normals of the per-step prediction (vectorised Box-Muller, rust/filter/normal.rs)
    normals: normal::NormalStream,
    // scratch, preallocated
    idx: Vec<u32>,
    /// resampling scratch, `n + 1` (rust/filter/resample.rs)
    marks: Vec<u32>,
    d_tmp: Vec<f64>,
    v_tmp: Vec<f64>,
    prev_d_tmp: Vec<f64>,
    prev_path_tmp: Vec<f64>,
}

impl ParticleFilter {
    /// `n_particles >= 1`, one wavelength (> 0, m) per channel slot, seeded generator; the hot
    /// loops run on the process's instruction-set path ([`Isa::selected`]: an error if
    /// `UWBPHASE_ISA` names a path this CPU lacks).
    pub fn new(
        n_particles: usize,
        wavelengths_m: &[f64],
        geometry: Geometry,
        params: FilterParams,
        seed: u64,
    ) -> CoreResult<Self> {
        if n_particles < 1 || n_particles > u32::MAX as usize {
            return Err(CoreError::invalid(
                "n_particles",
                "an integer in [1, 2^32)",
                n_particles,
            ));
        }
        if wavelengths_m.is_empty() {
            return Err(CoreError::invalid(
                "wavelengths_m",
                "at least one channel slot",
                "an empty list",
            ));
        }
        for &l in wavelengths_m {
            check_positive("wavelengths_m", l)?;
        }
        params.validate()?;
        let isa = Isa::selected()?;
        let n = n_particles;
        let k = wavelengths_m.len();
        let uniform = 1.0 / n as f64;
        Ok(Self {
            n,
            params,
            range_noise: RangeNoise::new(params.range_std_m, params.range_dof)?,
            geometry,
            wavelengths_m: wavelengths_m.to_vec(),
            d_m: vec![f64::NAN; n],
            v_mps: vec![f64::NAN; n],
            prev_d_m: vec![f64::NAN; n * k],
            prev_path_m: vec![f64::NAN; n * k],
            log_w: vec![-(n as f64).ln(); n],
            w: vec![uniform; n],
            ess: f64::NAN,
            initialized: false,
            isa,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            normals: normal::NormalStream::new(seed),
            idx: vec![0; n],
            marks: vec![0; n + 1],
            d_tmp: vec![0.0; n],
            v_tmp: vec![0.0; n],
            prev_d_tmp: vec![0.0; n * k],
            prev_path_tmp: vec![0.0; n * k],
        })
    }

    /// Number of particles.
    pub fn n_particles(&self) -> usize {
        self.n
    }

    /// Number of channel slots.
    pub fn n_slots(&self) -> usize {
        self.wavelengths_m.len()
    }

    /// Parameters.
    pub fn params(&self) -> &FilterParams {
        &self.params
    }

    /// Instruction-set path of the hot loops.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Runs the hot loops on `isa` from now on (error if this CPU lacks it): every path gives
    /// the same bits, so this changes only the speed.
    pub fn set_isa(&mut self, isa: Isa) -> CoreResult<()> {
        if !isa.is_available() {
            return Err(CoreError::invalid(
                "isa",
                "an instruction-set path this CPU has",
                isa,
            ));
        }
        self.isa = isa;
        Ok(())
    }

    /// True after [`initialize`](Self::initialize).
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }

    /// Current effective sample size (NaN before initialisation).
    pub fn ess(&self) -> f64 {
        self.ess
    }

    /// Particle distances, m.
    pub fn d_m(&self) -> &[f64] {
        &self.d_m
    }

    /// Particle velocities, m/s.
    pub fn v_mps(&self) -> &[f64] {
        &self.v_mps
    }

    /// Normalised weights.
    pub fn weights(&self) -> &[f64] {
        &self.w
    }

    /// Normalised log weights.
    pub fn log_weights(&self) -> &[f64] {
        &self.log_w
    }

    /// Previous distance of one slot for every particle (NaN: none), m.
    pub fn prev_d_of_slot(&self, slot: usize) -> Option<&[f64]> {
        (slot < self.n_slots()).then(|| &self.prev_d_m[slot * self.n..(slot + 1) * self.n])
    }

    /// Previous distances as a row-major `[n_particles, n_slots]` array.
    pub fn prev_d_rows(&self) -> Vec<f64> {
        let k = self.n_slots();
        let mut out = vec![0.0; self.n * k];
        for c in 0..k {
            for i in 0..self.n {
                out[i * k + c] = self.prev_d_m[c * self.n + i];
            }
        }
        out
    }

    /// `out[i] = offset + scale * z_i`, `z_i ~ N(0, 1)` in order (generator state in a local,
    /// so it stays in registers).
    fn fill_normal(rng: &mut Xoshiro256PlusPlus, out: &mut [f64], offset: f64, scale: f64) {
        let mut local = rng.clone();
        for x in out.iter_mut() {
            let z: f64 = local.sample(StandardNormal);
            *x = offset + scale * z;
        }
        *rng = local;
    }

    /// Draws the particles: `d ~ N(z, init_std_m^2)`, `v ~ N(v0, init_std_mps^2)`, equal
    /// weights, `prev_d = NaN`. Draws all `d` first, then all `v`.
    pub fn initialize(&mut self, distance_m: f64, velocity_mps: f64) -> CoreResult<()> {
        check_finite("distance_m", distance_m)?;
        check_finite("velocity_mps", velocity_mps)?;
        let (sd, sv) = (self.params.init_std_m, self.params.init_std_mps);
        Self::fill_normal(&mut self.rng, &mut self.d_m, distance_m, sd);
        Self::fill_normal(&mut self.rng, &mut self.v_mps, velocity_mps, sv);
        self.prev_d_m.fill(f64::NAN);
        self.prev_path_m.fill(f64::NAN);
        self.reset_weights();
        self.initialized = true;
        Ok(())
    }

    /// [`initialize`](Self::initialize) with spreads of its own: `d ~ N(d0, sd^2)`,
    /// `v ~ N(v0, sv^2)` (a start from a fitted line and its standard errors).
    pub fn initialize_with_spread(
        &mut self,
        distance_m: f64,
        velocity_mps: f64,
        sd_m: f64,
        sv_mps: f64,
    ) -> CoreResult<()> {
        check_finite("distance_m", distance_m)?;
        check_finite("velocity_mps", velocity_mps)?;
        check_non_negative("sd_m", sd_m)?;
        check_non_negative("sv_mps", sv_mps)?;
        Self::fill_normal(&mut self.rng, &mut self.d_m, distance_m, sd_m);
        Self::fill_normal(&mut self.rng, &mut self.v_mps, velocity_mps, sv_mps);
        self.prev_d_m.fill(f64::NAN);
        self.prev_path_m.fill(f64::NAN);
        self.reset_weights();
        self.initialized = true;
        Ok(())
    }

    /// The wavelength of each channel slot, m.
    pub fn wavelengths_m(&self) -> &[f64] {
        &self.wavelengths_m
    }

    /// Forgets the state (a time jump or a lost track): [`is_initialized`](Self::is_initialized)
    /// is false until the next initialisation.
    pub fn reset(&mut self) {
        self.initialized = false;
        self.ess = f64::NAN;
    }

    /// Keeps every particle inside the observable state: `d` in `[d_min, d_max]`, `|v| <=
    /// v_max` (clamps: a particle pushed past a bound waits there for the measurements).
    pub fn constrain(&mut self, d_min_m: f64, d_max_m: f64, v_max_mps: f64) {
        let n = self.n;
        self.isa.run(Constrain {
            d_m: &mut self.d_m[..n],
            v_mps: &mut self.v_mps[..n],
            bounds: StateBounds {
                d_min_m,
                d_max_m,
                v_max_mps,
            },
        });
    }

    fn reset_weights(&mut self) {
        // w = 1 / N
        self.log_w.fill(-(self.n as f64).ln());
        self.w.fill(1.0 / self.n as f64);
        self.ess = self.n as f64;
    }

    fn check_initialized(&self, what: &str) -> CoreResult<()> {
        if self.initialized {
            Ok(())
        } else {
            Err(CoreError::InvalidState(format!(
                "{what}: expected an initialised filter, got one that was never initialised \
                 (call initialize first)"
            )))
        }
    }

    /// Constant-velocity prediction over `dt_s >= 0`:
    /// `d += v dt + e_d`, `v += e_v`, `e ~ N(0, (sigma sqrt(dt / ref_dt))^2)`; then, with
    /// `offset_std_m > 0`, the offset diffusion `d += delta`, `prev_d[c] += delta` for every
    /// slot, `delta ~ N(0, (offset_std_m sqrt(dt / ref_dt))^2)`. The draws come from the bulk
    /// normal stream block by block (see [`motion::predict_drawing`]).
    pub fn predict(&mut self, dt_s: f64) -> CoreResult<()> {
        self.predict_within(dt_s, None)
    }

    /// [`predict`](Self::predict), then [`constrain`](Self::constrain) into `bounds` (none:
    /// no constraint) in the same pass (the same bits as the two calls).
    pub fn predict_within(&mut self, dt_s: f64, bounds: Option<StateBounds>) -> CoreResult<()> {
        self.check_initialized("predict")?;
        check_non_negative("dt_s", dt_s)?;
        let ref_dt = self.params.process_noise_ref_dt_s;
        let noise = motion::StepNoise {
            d_m: motion::scaled_process_std(self.params.process_std_m, dt_s, ref_dt),
            v_mps: motion::scaled_process_std(self.params.process_std_mps, dt_s, ref_dt),
            offset_m: motion::scaled_process_std(self.params.offset_std_m, dt_s, ref_dt),
        };
        motion::predict_drawing_within(
            self.isa,
            &mut self.normals,
            &mut self.d_m,
            &mut self.v_mps,
            &mut self.prev_d_m,
            dt_s,
            noise,
            bounds,
        )
    }

    /// Weighted mean distance `sum w d` (NaN before initialisation).
    pub fn mean_d_m(&self) -> f64 {
        if !self.initialized {
            return f64::NAN;
        }
        let n = self.n;
        self.isa.run(Dot(self.isa, &self.w[..n], &self.d_m[..n]))
    }

    /// Measurement update for channel `slot` with one coarse range `range_m` (NaN: no range
    /// term) and phase change `dphi_rad` (NaN: no phase term); see
    /// [`update_candidates`](Self::update_candidates).
    pub fn update(&mut self, slot: usize, range_m: f64, dphi_rad: f64) -> CoreResult<f64> {
        if range_m.is_infinite() {
            return Err(CoreError::invalid(
                "range_m",
                "a finite number or NaN",
                range_m,
            ));
        }
        if range_m.is_nan() {
            self.update_candidates(slot, &[], &[], dphi_rad)
        } else {
            self.update_candidates(slot, &[range_m], &[1.0], dphi_rad)
        }
    }

    /// Measurement update for channel `slot` with the range candidates `ranges_m` (weights
    /// `range_weights`, same length; empty: no range term) and phase change `dphi_rad` (NaN:
    /// no phase term):
    /// `log w += log sum_k pi_k f(z_k - d) + log p(dphi | d, prev_d[slot])`,
    /// `pi_k = c_k / sum_j c_j`, then `prev_d[slot] = d` for every particle, log-sum-exp
    /// normalisation. Returns the ESS.
    pub fn update_candidates(
        &mut self,
        slot: usize,
        ranges_m: &[f64],
        range_weights: &[f64],
        dphi_rad: f64,
    ) -> CoreResult<f64> {
        self.update_robust(slot, ranges_m, range_weights, dphi_rad, Outliers::NONE)
    }

    /// [`update_candidates`](Self::update_candidates) with the outlier components of
    /// [`Outliers`]: the range term `(1 - eps) sum_k pi_k f(z_k - d) + eps u` and the phase
    /// term `p_in N_w + (1 - p_in) / (2 pi)` (max-mixtures, rust/filter/likelihood.rs).
    pub fn update_robust(
        &mut self,
        slot: usize,
        ranges_m: &[f64],
        range_weights: &[f64],
        dphi_rad: f64,
        outliers: Outliers,
    ) -> CoreResult<f64> {
        self.check_initialized("update")?;
        if slot >= self.n_slots() {
            return Err(CoreError::invalid(
                "slot",
                format!("a channel slot in [0, {})", self.n_slots()),
                slot,
            ));
        }
        if dphi_rad.is_infinite() {
            return Err(CoreError::invalid(
                "dphi_rad",
                "a finite number or NaN",
                dphi_rad,
            ));
        }
        let range = RangeMixture::new(self.range_noise, ranges_m, range_weights)?
            .with_outliers(outliers.range_weight, outliers.range_density_per_m)?;
        let phase = if dphi_rad.is_nan() {
            None
        } else {
            Some(
                PhaseLikelihood::new(
                    dphi_rad,
                    self.wavelengths_m[slot],
                    self.params.phase_std_rad,
                )?
                .with_inlier_probability(outliers.phase_inlier_probability)?,
            )
        };
        // the offset diffusion moved prev_d: L(prev_d) is recomputed instead of cached
        let fresh = !self.caches_paths();
        // dispatch once to a monomorphised loop without per-particle branches on the options
        let max = match (phase.is_some(), fresh) {
            (false, false) => self.dispatch_range::<false, false>(slot, range, phase),
            (false, true) => self.dispatch_range::<false, true>(slot, range, phase),
            (true, false) => self.dispatch_range::<true, false>(slot, range, phase),
            (true, true) => self.dispatch_range::<true, true>(slot, range, phase),
        };
        match weights::normalize_with_max(self.isa, &mut self.log_w, &mut self.w, max) {
            Ok(ess) => {
                self.ess = ess;
                Ok(ess)
            }
            Err(e) => {
                // cannot happen with validated inputs; never leave NaN weights behind
                self.initialized = false;
                self.ess = f64::NAN;
                Err(e)
            }
        }
    }

    fn dispatch_range<const PHASE: bool, const FRESH: bool>(
        &mut self,
        slot: usize,
        range: RangeMixture,
        phase: Option<PhaseLikelihood>,
    ) -> f64 {
        use range_code as c;
        let (s, r, p) = (slot, range, phase);
        match range.kind() {
            RangeKind::None => self.update_pass::<{ c::NONE }, PHASE, FRESH>(s, r, p),
            RangeKind::GaussianSingle => {
                self.update_pass::<{ c::GAUSSIAN_SINGLE }, PHASE, FRESH>(s, r, p)
            }
            RangeKind::GaussianMixture => {
                self.update_pass::<{ c::GAUSSIAN_MIXTURE }, PHASE, FRESH>(s, r, p)
            }
            RangeKind::StudentT3Single => {
                self.update_pass::<{ c::STUDENT_T3_SINGLE }, PHASE, FRESH>(s, r, p)
            }
            RangeKind::StudentT3 => self.update_pass::<{ c::STUDENT_T3 }, PHASE, FRESH>(s, r, p),
            RangeKind::StudentT3Fixed => {
                self.update_pass::<{ c::STUDENT_T3_FIXED }, PHASE, FRESH>(s, r, p)
            }
            RangeKind::StudentT => self.update_pass::<{ c::STUDENT_T }, PHASE, FRESH>(s, r, p),
        }
    }

    /// Likelihood pass over the particles of `slot`; returns the maximum log weight.
    #[inline(always)]
    fn update_pass<const RANGE: u8, const PHASE: bool, const FRESH: bool>(
        &mut self,
        slot: usize,
        range: RangeMixture,
        phase: Option<PhaseLikelihood>,
    ) -> f64 {
        let n = self.n;
        let pass = Pass::<RANGE, PHASE, FRESH> {
            geometry: self.geometry,
            range,
            phase: phase.unwrap_or(PhaseLikelihood::NONE),
            d_m: &self.d_m[..n],
            log_w: &mut self.log_w[..n],
            prev_d_m: &mut self.prev_d_m[slot * n..(slot + 1) * n],
            prev_path_m: &mut self.prev_path_m[slot * n..(slot + 1) * n],
            // (the resampling's scratch, free between resamplings)
            range_scratch: (self.isa == Isa::Baseline).then(|| &mut self.d_tmp[..n]),
        };
        self.isa.run(pass)
    }

    /// True if `ESS < ess_threshold * N`.
    pub fn needs_resample(&self) -> bool {
        self.initialized && self.ess < self.params.ess_threshold * self.n as f64
    }

    /// Systematic resampling with a fresh `u0 ~ U[0, 1)` when `ESS < ess_threshold * N`;
    /// returns whether it resampled.
    pub fn resample_if_needed(&mut self) -> bool {
        if self.needs_resample() {
            let u0: f64 = self.rng.random();
            self.resample_with(u0);
            true
        } else {
            false
        }
    }

    /// Systematic resampling with the given uniform `u0` in [0, 1); weights reset to `1/N`.
    pub fn resample(&mut self, u0: f64) -> CoreResult<()> {
        self.check_initialized("resample")?;
        if !(0.0..1.0).contains(&u0) {
            return Err(CoreError::invalid("u0", "a uniform in [0, 1)", u0));
        }
        self.resample_with(u0);
        Ok(())
    }

    /// True if the update reads the cached `L(prev_d)`: only without the offset diffusion,
    /// which moves `prev_d` every prediction (then the update recomputes `L(prev_d)`).
    fn caches_paths(&self) -> bool {
        self.params.offset_std_m <= 0.0
    }

    fn resample_with(&mut self, u0: f64) {
        let n = self.n;
        // with the offset diffusion on, the cached L(prev_d) is never read, so not gathered
        let with_paths = self.caches_paths();
        let arrays = Gathered {
            isa: self.isa,
            u0,
            w: &self.w[..n],
            marks: &mut self.marks,
            idx: &mut self.idx[..n],
            d: (&self.d_m, &mut self.d_tmp),
            v: (&self.v_mps, &mut self.v_tmp),
            prev_d: (&self.prev_d_m, &mut self.prev_d_tmp),
            prev_path: with_paths.then_some((&self.prev_path_m, &mut self.prev_path_tmp)),
        };
        self.isa.run(arrays);
        // the gathered copies become the particles (swaps, no allocation)
        if with_paths {
            std::mem::swap(&mut self.prev_path_m, &mut self.prev_path_tmp);
        }
        std::mem::swap(&mut self.d_m, &mut self.d_tmp);
        std::mem::swap(&mut self.v_mps, &mut self.v_tmp);
        std::mem::swap(&mut self.prev_d_m, &mut self.prev_d_tmp);
        self.reset_weights();
    }

    /// Weighted mean distance, mean velocity and distance std (NaN before initialisation).
    pub fn estimate(&self) -> Estimate {
        if !self.initialized {
            return Estimate::NAN;
        }
        let n = self.n;
        self.isa.run(Moments {
            isa: self.isa,
            w: &self.w[..n],
            d_m: &self.d_m[..n],
            v_mps: &self.v_mps[..n],
        })
    }
}

/// Operands of [`ParticleFilter::constrain`].
struct Constrain<'a> {
    d_m: &'a mut [f64],
    v_mps: &'a mut [f64],
    bounds: StateBounds,
}

impl Kernel for Constrain<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        motion::clamp_state(self.d_m, self.v_mps, self.bounds);
    }
}

/// Operands of `sum x y` (`weights::dot_lanes`) on a path.
struct Dot<'a>(Isa, &'a [f64], &'a [f64]);

impl Kernel for Dot<'_> {
    type Output = f64;
    #[inline(always)]
    fn run(self) -> f64 {
        weights::dot_lanes(self.0, self.1, self.2)
    }
}

/// Operands of the posterior moments.
struct Moments<'a> {
    isa: Isa,
    w: &'a [f64],
    d_m: &'a [f64],
    v_mps: &'a [f64],
}

impl Kernel for Moments<'_> {
    type Output = Estimate;
    #[inline(always)]
    fn run(self) -> Estimate {
        weighted_moments(self.isa, self.w, self.d_m, self.v_mps)
    }
}

/// `mean_d = sum w d`, `mean_v = sum w v`, `std_d = sqrt(sum w (d - mean_d)^2)` (sums as in
/// `weights::sum_pairs`).
#[inline(always)]
fn weighted_moments(isa: Isa, w: &[f64], d_m: &[f64], v_mps: &[f64]) -> Estimate {
    let n = w.len().min(d_m.len()).min(v_mps.len());
    let (w, d, v) = (&w[..n], &d_m[..n], &v_mps[..n]);
    let mean_d = weights::dot_lanes(isa, w, d);
    let mean_v = weights::dot_lanes(isa, w, v);
    // var = sum w (d - mean)^2 (weights < 1e-150 are left out: w r^2 could be subnormal,
    // ~100x slower)
    let tiny = weights::TINY_WEIGHT;
    let var = weights::sum_pairs(isa, w, d, |wi, di| {
        let r = di - mean_d;
        let wi = if wi > tiny { wi } else { 0.0 };
        wi * r * r
    });
    Estimate {
        mean_d_m: mean_d,
        mean_v_mps: mean_v,
        std_d_m: var.sqrt(),
    }
}

/// Operands of one likelihood pass (one channel slot); `RANGE` is a [`range_code`], `PHASE`
/// whether there is a phase term, `FRESH` see [`Pass::run`].
struct Pass<'a, const RANGE: u8, const PHASE: bool, const FRESH: bool> {
    geometry: Geometry,
    range: RangeMixture,
    phase: PhaseLikelihood,
    d_m: &'a [f64],
    log_w: &'a mut [f64],
    prev_d_m: &'a mut [f64],
    prev_path_m: &'a mut [f64],
    /// On the baseline path: where the Student-t range terms go in a first pass, eight
    /// particles side by side (see [`Pass::run`]); `None`: computed in the main loop.
    range_scratch: Option<&'a mut [f64]>,
}

impl<const RANGE: u8, const PHASE: bool, const FRESH: bool> Kernel
    for Pass<'_, RANGE, PHASE, FRESH>
{
    type Output = f64;

    /// `log w += log p(z | d) + log p(dphi | d, prev_d)`, then `prev_d = d`, `L(prev_d) = L(d)`;
    /// returns the maximum log weight. `FRESH`: recompute `L(prev_d)` (the offset diffusion
    /// moved `prev_d`) instead of using the cache. No reductions and no data-dependent
    /// branches in the main loop (vectorisable); the maximum is a second pass.
    ///
    /// On the baseline path the Student-t range term (its logarithm a division and a chain of
    /// nine dependent multiply-adds) goes first, eight particles side by side into the scratch
    /// ([`RangeMixture::log_t3_single_into`], the same bits), and the main loop reads it:
    /// one SSE2 vector's chain at a time left the two-lane path waiting.
    #[inline(always)]
    fn run(mut self) -> f64 {
        let n = self.d_m.len();
        match self.range_scratch.take() {
            Some(scratch) if RANGE == range_code::STUDENT_T3_SINGLE => {
                let scratch = &mut scratch[..n];
                self.range.log_t3_single_into(self.d_m, scratch);
                self.main_loop(|i, _| scratch[i])
            }
            _ => {
                let range = self.range;
                self.main_loop(|_, d| match RANGE {
                    range_code::GAUSSIAN_SINGLE => range.log_gaussian_single(d),
                    range_code::GAUSSIAN_MIXTURE => range.log_gaussian_mixture(d),
                    range_code::STUDENT_T3_SINGLE => range.log_t3_single(d),
                    range_code::STUDENT_T3 => range.log_t3(d),
                    range_code::STUDENT_T3_FIXED => range.log_t3_fixed(d),
                    range_code::STUDENT_T => range.log_t(d),
                    _ => 0.0,
                })
            }
        }
    }
}

impl<const RANGE: u8, const PHASE: bool, const FRESH: bool> Pass<'_, RANGE, PHASE, FRESH> {
    /// The loop of [`Pass::run`], `range_of(i, d)` the range term of particle `i` at `d`.
    #[inline(always)]
    fn main_loop(self, range_of: impl Fn(usize, f64) -> f64) -> f64 {
        let n = self.d_m.len();
        let (log_w, prev_d, prev_path) = (
            &mut self.log_w[..n],
            &mut self.prev_d_m[..n],
            &mut self.prev_path_m[..n],
        );
        for i in 0..n {
            let d = self.d_m[i];
            // L(d), stored for the next update of this slot
            let path = self.geometry.path_m(d);
            let mut ll = 0.0;
            // log p(z | d) = log sum_k pi_k f(z_k - d)
            ll += range_of(i, d);
            if PHASE {
                // L(prev_d): NaN without a previous distance on this slot
                let lp = if FRESH {
                    self.geometry.path_m(prev_d[i])
                } else {
                    prev_path[i]
                };
                let t = self.phase.log_p_from_paths(path, lp);
                // no previous distance on this slot: no phase term (a select, not a branch)
                ll += if lp.is_nan() { 0.0 } else { t };
            }
            // log w <- log w_prev + log p(z | x)
            log_w[i] += ll;
            prev_d[i] = d;
            if !FRESH {
                // (FRESH never reads the cache)
                prev_path[i] = path;
            }
        }
        weights::max_ignoring_nan(log_w)
    }
}

/// Operands of one resampling: the uniform, weights, scratch, and `(particles, gathered copy)`
/// per array (the per-slot arrays slot-major, `n` per slot).
struct Gathered<'a> {
    isa: Isa,
    u0: f64,
    w: &'a [f64],
    marks: &'a mut [u32],
    idx: &'a mut [u32],
    d: (&'a [f64], &'a mut [f64]),
    v: (&'a [f64], &'a mut [f64]),
    prev_d: (&'a [f64], &'a mut [f64]),
    prev_path: Option<(&'a [f64], &'a mut [f64])>,
}

impl<'a> Kernel for Gathered<'a> {
    type Output = ();

    /// Systematic indices (rust/filter/resample.rs), then `copy[j] = particles[idx[j]]` for
    /// every array, four arrays per pass (one index load for four copies).
    #[inline(always)]
    fn run(self) {
        resample::systematic_unchecked(self.isa, self.w, self.u0, self.marks, self.idx);
        let idx = &*self.idx;
        let n = idx.len();
        let rows = |(src, out): (&'a [f64], &'a mut [f64])| {
            src.chunks_exact(n).zip(out.chunks_exact_mut(n))
        };
        let arrays = std::iter::once(self.d)
            .chain(std::iter::once(self.v))
            .chain(rows(self.prev_d))
            .chain(self.prev_path.into_iter().flat_map(rows));
        gather_all(idx, arrays);
    }
}

/// [`gather`] of every `(src, out)` pair of `arrays`, up to four per pass.
#[inline(always)]
fn gather_all<'a>(idx: &[u32], mut arrays: impl Iterator<Item = (&'a [f64], &'a mut [f64])>) {
    while let Some(a) = arrays.next() {
        let Some(b) = arrays.next() else {
            return gather(idx, [a.0], [a.1]);
        };
        let Some(c) = arrays.next() else {
            return gather(idx, [a.0, b.0], [a.1, b.1]);
        };
        let Some(d) = arrays.next() else {
            return gather(idx, [a.0, b.0, c.0], [a.1, b.1, c.1]);
        };
        gather(idx, [a.0, b.0, c.0, d.0], [a.1, b.1, c.1, d.1]);
    }
}

/// `out[k][j] = src[k][idx[j]]` for `j < idx.len()` and each of the `K` arrays (indices are
/// below `idx.len()` by construction; the clamp lets the compiler drop the bounds checks).
#[inline(always)]
fn gather<const K: usize>(idx: &[u32], src: [&[f64]; K], out: [&mut [f64]; K]) {
    let n = idx.len();
    let src = src.map(|s| &s[..n]);
    let out = out.map(|o| &mut o[..n]);
    for (j, &i) in idx.iter().enumerate() {
        let i = (i as usize).min(n - 1);
        for k in 0..K {
            out[k][j] = src[k][i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wrap_rad;
    use std::f64::consts::PI;

    use crate::testing::{rover, wavelengths_m as wavelengths};

    fn filter(n: usize, seed: u64) -> ParticleFilter {
        ParticleFilter::new(n, &wavelengths(), rover(), FilterParams::paper(), seed).unwrap()
    }

    /// Distance of a target at rest until 0.5 s, then accelerating at 2 m/s^2 up to 1.7 m/s.
    fn truth_m(t_s: f64) -> f64 {
        let (d0, t0, acc, v_max) = (1.5, 0.5, 2.0, 1.7);
        let t_acc = v_max / acc;
        if t_s < t0 {
            d0
        } else if t_s < t0 + t_acc {
            d0 + 0.5 * acc * (t_s - t0).powi(2)
        } else {
            d0 + 0.5 * acc * t_acc * t_acc + v_max * (t_s - t0 - t_acc)
        }
    }

    /// Feeds truth + noise (two interleaved channels, 125 captures/s); returns
    /// `(truth, estimate)` per capture.
    fn run(
        pf: &mut ParticleFilter,
        truth: impl Fn(f64) -> f64,
        n_steps: usize,
        use_phase: bool,
        seed: u64,
    ) -> Vec<(f64, Estimate)> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let g = rover();
        let lambda = wavelengths();
        let dt = 0.008;
        let mut prev_truth = [f64::NAN; 2];
        let mut out = Vec::new();
        for step in 0..n_steps {
            let t = step as f64 * dt;
            let slot = step % 2;
            let d = truth(t);
            let n1: f64 = rng.sample(StandardNormal);
            let n2: f64 = rng.sample(StandardNormal);
            let z = d + 0.07 * n1;
            // dphi = wrap(-2 pi (L(d) - L(d_prev)) / lambda + noise)
            let dphi = if use_phase && prev_truth[slot].is_finite() {
                wrap_rad(
                    -2.0 * PI * (g.path_m(d) - g.path_m(prev_truth[slot])) / lambda[slot]
                        + 0.04 * n2,
                )
            } else {
                f64::NAN
            };
            prev_truth[slot] = d;
            if step == 0 {
                pf.initialize(z, 0.0).unwrap();
            } else {
                pf.predict(dt).unwrap();
            }
            let ess = pf.update(slot, z, dphi).unwrap();
            assert!(ess >= 1.0 && ess <= pf.n_particles() as f64);
            out.push((d, pf.estimate()));
            pf.resample_if_needed();
        }
        out
    }

    fn rms_error(track: &[(f64, Estimate)]) -> f64 {
        (track
            .iter()
            .map(|(d, e)| (e.mean_d_m - d).powi(2))
            .sum::<f64>()
            / track.len() as f64)
            .sqrt()
    }

    #[test]
    fn same_seed_gives_identical_output() {
        let a = run(&mut filter(500, 7), truth_m, 200, true, 1);
        let b = run(&mut filter(500, 7), truth_m, 200, true, 1);
        let c = run(&mut filter(500, 8), truth_m, 200, true, 1);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn every_instruction_set_path_gives_the_same_bits() {
        // both range models (Gaussian / Student-t) and both prev_d caches (offset diffusion
        // off / on), phase on: every hot loop runs, including resampling
        for params in [FilterParams::paper(), FilterParams::default()] {
            let track_on = |isa: Isa| {
                let mut pf = ParticleFilter::new(700, &wavelengths(), rover(), params, 9).unwrap();
                pf.set_isa(isa).unwrap();
                assert_eq!(pf.isa(), isa);
                run(&mut pf, truth_m, 150, true, 4)
            };
            let base = track_on(Isa::Baseline);
            for isa in Isa::available() {
                let other = track_on(isa);
                assert!(
                    base.iter().zip(&other).all(|((_, a), (_, b))| {
                        [a.mean_d_m, a.mean_v_mps, a.std_d_m].map(f64::to_bits)
                            == [b.mean_d_m, b.mean_v_mps, b.std_d_m].map(f64::to_bits)
                    }),
                    "{isa} differs from the baseline"
                );
            }
        }
        let mut pf = filter(10, 0);
        for isa in Isa::ALL {
            assert_eq!(pf.set_isa(isa).is_ok(), isa.is_available());
        }
    }

    /// `(rms error, mean error, rms of the error about its mean)` of a track.
    fn error_stats(track: &[(f64, Estimate)]) -> (f64, f64, f64) {
        let n = track.len() as f64;
        let mean = track.iter().map(|(d, e)| e.mean_d_m - d).sum::<f64>() / n;
        let jitter = (track
            .iter()
            .map(|(d, e)| (e.mean_d_m - d - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        (rms_error(track), mean, jitter)
    }

    #[test]
    fn static_target_converges() {
        // range only, 7 cm per capture: far below the single-measurement noise
        let track = run(&mut filter(1000, 3), |_| 2.5, 400, false, 11);
        let (rms, _, _) = error_stats(&track[300..]);
        assert!(rms < 0.03, "rms {rms}");
        assert!(track.last().unwrap().1.std_d_m < 0.03);
        // with phase: the posterior collapses to sub-mm and the velocity to ~0
        let track = run(&mut filter(1000, 3), |_| 2.5, 400, true, 11);
        let (rms, _, jitter) = error_stats(&track[300..]);
        let last = track.last().unwrap().1;
        assert!(rms < 0.035, "rms {rms}");
        assert!(jitter < 0.001, "jitter {jitter}");
        assert!(last.std_d_m < 0.002, "std {}", last.std_d_m);
        assert!(last.mean_v_mps.abs() < 0.05, "v {}", last.mean_v_mps);
    }

    #[test]
    fn moving_target_is_followed_with_mm_error_using_phase() {
        // up to 1.7 m/s: 2.7 cm per same-channel interval, beyond both channels' phase
        // ambiguity; the last second is entirely at 1.7 m/s
        let n_steps = 375; // 3 s
        let tail = n_steps - 125;
        let with_phase = run(&mut filter(1000, 5), truth_m, n_steps, true, 21);
        let range_only = run(&mut filter(1000, 5), truth_m, n_steps, false, 21);
        let (rms_phase, _, jitter_phase) = error_stats(&with_phase[tail..]);
        let (rms_range, _, jitter_range) = error_stats(&range_only[tail..]);
        let last = with_phase.last().unwrap().1;
        // the phase tracks the motion to sub-mm; the absolute offset is the coarse error at
        // the time the phase locked in (well below the 7 cm range noise)
        assert!(jitter_phase < 0.001, "jitter with phase {jitter_phase}");
        assert!(
            jitter_phase < 0.1 * jitter_range,
            "{jitter_phase} vs {jitter_range}"
        );
        assert!(last.std_d_m < 0.002, "posterior std {}", last.std_d_m);
        assert!(rms_phase < 0.035, "rms with phase {rms_phase}");
        assert!(rms_range < 0.035, "rms range only {rms_range}");
        assert!(
            (last.mean_v_mps - 1.7).abs() < 0.05,
            "v {}",
            last.mean_v_mps
        );
    }

    #[test]
    fn predict_within_is_predict_then_constrain() {
        // tight bounds, so that both sides of both clamps act on some particles
        let bounds = StateBounds {
            d_min_m: 1.98,
            d_max_m: 2.02,
            v_max_mps: 0.03,
        };
        for params in [FilterParams::paper(), FilterParams::default()] {
            let mut a = ParticleFilter::new(777, &wavelengths(), rover(), params, 3).unwrap();
            a.initialize(2.0, 0.0).unwrap();
            let mut b = a.clone();
            for step in 0..4 {
                a.predict(0.008).unwrap();
                a.constrain(bounds.d_min_m, bounds.d_max_m, bounds.v_max_mps);
                b.predict_within(0.008, Some(bounds)).unwrap();
                a.update(step % 2, 2.0, 0.1).unwrap();
                b.update(step % 2, 2.0, 0.1).unwrap();
            }
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a.d_m()), bits(b.d_m()));
            assert_eq!(bits(a.v_mps()), bits(b.v_mps()));
            assert_eq!(bits(&a.prev_d_rows()), bits(&b.prev_d_rows()));
            assert!(a.d_m().contains(&bounds.d_max_m) && a.v_mps().contains(&-bounds.v_max_mps));
        }
        let mut pf = filter(10, 0);
        assert!(pf.predict_within(0.008, None).is_err(), "not initialised");
    }

    #[test]
    fn a_range_outlier_does_not_poison_the_weights() {
        let mut pf = filter(200, 1);
        pf.initialize(2.0, 0.0).unwrap();
        pf.update(0, 2.0, f64::NAN).unwrap();
        pf.predict(0.008).unwrap();
        // a wrong CFAR peak 3 m away
        let ess = pf.update(1, 5.0, f64::NAN).unwrap();
        assert!(ess.is_finite());
        assert!(pf.weights().iter().all(|w| w.is_finite()));
        assert!((pf.weights().iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(pf.estimate().mean_d_m.is_finite());
    }

    #[test]
    fn update_sets_prev_d_even_without_terms() {
        let mut pf = filter(50, 1);
        pf.initialize(2.0, 0.0).unwrap();
        assert!(pf.prev_d_of_slot(1).unwrap().iter().all(|x| x.is_nan()));
        pf.update(1, f64::NAN, f64::NAN).unwrap();
        assert_eq!(pf.prev_d_of_slot(1).unwrap(), pf.d_m());
        assert!(pf.prev_d_of_slot(0).unwrap().iter().all(|x| x.is_nan()));
        let rows = pf.prev_d_rows();
        assert_eq!(rows[1], pf.d_m()[0]);
        assert!(rows[0].is_nan());
        assert!((pf.ess() - 50.0).abs() < 1e-9);
    }

    #[test]
    fn resampling_reuses_the_preallocated_buffers() {
        let mut pf = filter(100, 2);
        pf.initialize(2.0, 0.0).unwrap();
        let buffers = [pf.d_m.as_ptr(), pf.d_tmp.as_ptr()];
        for _ in 0..5 {
            pf.predict(0.008).unwrap();
            pf.update(0, 2.0, f64::NAN).unwrap();
            pf.resample(0.5).unwrap();
            assert!(buffers.contains(&pf.d_m.as_ptr()));
            assert_eq!(pf.ess(), 100.0);
        }
    }

    #[test]
    fn invalid_use_is_an_error() {
        let mut pf = filter(10, 0);
        assert!(pf.update(0, 1.0, f64::NAN).is_err());
        assert!(pf.predict(0.01).is_err());
        assert!(pf.estimate().mean_d_m.is_nan());
        pf.initialize(1.0, 0.0).unwrap();
        assert!(pf.update(2, 1.0, f64::NAN).is_err());
        assert!(pf.update(0, f64::INFINITY, f64::NAN).is_err());
        assert!(pf.predict(-0.01).is_err());
        assert!(pf.resample(1.0).is_err());
        assert!(ParticleFilter::new(0, &[0.04], rover(), FilterParams::default(), 0).is_err());
        assert!(ParticleFilter::new(10, &[], rover(), FilterParams::default(), 0).is_err());
        assert!(ParticleFilter::new(10, &[-0.04], rover(), FilterParams::default(), 0).is_err());
        let bad = FilterParams {
            range_std_m: 0.0,
            ..FilterParams::default()
        };
        assert!(ParticleFilter::new(10, &[0.04], rover(), bad, 0).is_err());
    }
}
