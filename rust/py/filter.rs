//! The particle filter (stage D) as a Python class.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::conversions::{data, geometry_of, to_count, to_u64_seed, to_usize};
use crate::filter::{FilterParams, ParticleFilter};
use crate::CoreError;

/// Particle filter over distance and velocity with per-channel phase memory.
#[pyclass(name = "ParticleFilter", module = "uwbphase._core")]
struct PyParticleFilter {
    inner: ParticleFilter,
}

#[pymethods]
impl PyParticleFilter {
    #[new]
    #[pyo3(signature = (n_particles, wavelengths_m, tx_position_m, rx_position_m, *,
        range_std_m, phase_std_rad, process_std_m, process_std_mps, init_std_m, init_std_mps,
        ess_threshold, process_noise_ref_dt_s, range_dof, offset_std_m, seed))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n_particles: i64,
        wavelengths_m: Vec<f64>,
        tx_position_m: Vec<f64>,
        rx_position_m: Vec<f64>,
        range_std_m: f64,
        phase_std_rad: f64,
        process_std_m: f64,
        process_std_mps: f64,
        init_std_m: f64,
        init_std_mps: f64,
        ess_threshold: f64,
        process_noise_ref_dt_s: f64,
        range_dof: f64,
        offset_std_m: f64,
        seed: i128,
    ) -> PyResult<Self> {
        let params = FilterParams {
            range_std_m,
            phase_std_rad,
            process_std_m,
            process_std_mps,
            init_std_m,
            init_std_mps,
            ess_threshold,
            process_noise_ref_dt_s,
            range_dof,
            offset_std_m,
        };
        let inner = ParticleFilter::new(
            to_count("n_particles", n_particles)?,
            &wavelengths_m,
            geometry_of(&tx_position_m, &rx_position_m)?,
            params,
            to_u64_seed(seed)?,
        )?;
        Ok(Self { inner })
    }

    /// Draws the particles around `distance_m` / `velocity_mps`.
    #[pyo3(signature = (distance_m, velocity_mps=0.0))]
    fn initialize(&mut self, py: Python<'_>, distance_m: f64, velocity_mps: f64) -> PyResult<()> {
        let pf = &mut self.inner;
        Ok(py.detach(|| pf.initialize(distance_m, velocity_mps))?)
    }

    /// Constant-velocity prediction over `dt_s`.
    fn predict(&mut self, py: Python<'_>, dt_s: f64) -> PyResult<()> {
        let pf = &mut self.inner;
        Ok(py.detach(|| pf.predict(dt_s))?)
    }

    /// Measurement update of channel `slot`: `ranges_m` one range (NaN: no range term) or a
    /// 1-D array of candidates (empty: none) with `range_weights` (None: equal weights);
    /// `dphi_rad` NaN: no phase term. Returns the ESS.
    #[pyo3(signature = (slot, ranges_m, dphi_rad, range_weights=None))]
    fn update(
        &mut self,
        py: Python<'_>,
        slot: i64,
        ranges_m: &Bound<'_, PyAny>,
        dphi_rad: f64,
        range_weights: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<f64> {
        let slot = to_usize("slot", slot)?;
        let z: Vec<f64> = if let Ok(x) = ranges_m.extract::<f64>() {
            if x.is_nan() {
                Vec::new()
            } else {
                vec![x]
            }
        } else if let Ok(a) = ranges_m.extract::<PyReadonlyArray1<'_, f64>>() {
            data(&a).into_owned()
        } else {
            return Err(CoreError::invalid(
                "ranges_m",
                "a float or a 1-D float64 array",
                ranges_m.get_type().name()?,
            )
            .into());
        };
        let w: Vec<f64> = match &range_weights {
            Some(a) => data(a).into_owned(),
            None => vec![1.0; z.len()],
        };
        let pf = &mut self.inner;
        Ok(py.detach(|| pf.update_candidates(slot, &z, &w, dphi_rad))?)
    }

    /// Systematic resampling if `ESS < ess_threshold * N`; returns whether it resampled.
    fn resample_if_needed(&mut self, py: Python<'_>) -> bool {
        let pf = &mut self.inner;
        py.detach(|| pf.resample_if_needed())
    }

    /// `(mean_d, mean_v, std_d)` of the weighted particles (NaN before initialisation).
    fn estimate(&self) -> (f64, f64, f64) {
        let e = self.inner.estimate();
        (e.mean_d_m, e.mean_v_mps, e.std_d_m)
    }

    /// Effective sample size (NaN before initialisation).
    #[getter]
    fn ess(&self) -> f64 {
        self.inner.ess()
    }

    /// True after `initialize`.
    #[getter]
    fn initialized(&self) -> bool {
        self.inner.is_initialized()
    }

    /// Copies of the particle state: `d`, `v`, `prev_d` `[n, k]`, `w`.
    fn particles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let pf = &self.inner;
        let d = PyDict::new(py);
        d.set_item("d", PyArray1::from_slice(py, pf.d_m()))?;
        d.set_item("v", PyArray1::from_slice(py, pf.v_mps()))?;
        d.set_item(
            "prev_d",
            PyArray1::from_vec(py, pf.prev_d_rows()).reshape([pf.n_particles(), pf.n_slots()])?,
        )?;
        d.set_item("w", PyArray1::from_slice(py, pf.weights()))?;
        Ok(d)
    }
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParticleFilter>()
}
