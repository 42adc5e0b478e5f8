//! The pyo3 seam: the only file that knows about Python (feature `python`).
//!
//! Every binding borrows the numpy arrays (no copy when contiguous, a copy otherwise),
//! releases the GIL around the work (`py.detach`), calls the core and returns numpy arrays.
//! [`CoreError`] becomes `ValueError` with the core's "expected ..., got ..." message.

mod wire;

use std::borrow::Cow;

use numpy::ndarray::Dimension;
use numpy::{
    Complex32, Complex64, Element, IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray,
    PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use pyo3::IntoPyObjectExt;

use crate::cfar::{self, CfarParams, Detections};
use crate::filter::{likelihood, motion, resample, weights, FilterParams, ParticleFilter};
use crate::geometry::{self, Geometry};
use crate::peak::{self, LosParams};
use crate::pipeline::{BatchOutput, CaptureOutput, Ranger, RangerParams, Stages};
use crate::spline::{upsampled_len, Upsampler};
use crate::{float_text, reliability, CirSample, CoreError, SPEED_OF_LIGHT_AIR_MPS};

fn value_error(e: CoreError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn to_usize(name: &'static str, value: i64) -> PyResult<usize> {
    usize::try_from(value)
        .map_err(|_| value_error(CoreError::invalid(name, "an integer >= 0", value)))
}

/// A count that must be at least 1 (factor, smoothing, number of particles).
fn to_count(name: &'static str, value: i64) -> PyResult<usize> {
    match usize::try_from(value) {
        Ok(v) if v >= 1 => Ok(v),
        _ => Err(value_error(CoreError::invalid(
            name,
            "an integer >= 1",
            value,
        ))),
    }
}

fn to_u64_seed(seed: i128) -> PyResult<u64> {
    u64::try_from(seed)
        .map_err(|_| value_error(CoreError::invalid("seed", "an integer in [0, 2**64)", seed)))
}

fn to_channel(value: i64) -> PyResult<u8> {
    u8::try_from(value).map_err(|_| {
        value_error(CoreError::invalid(
            "channel",
            "a channel number in [0, 255]",
            value,
        ))
    })
}

fn position(name: &'static str, v: &[f64]) -> PyResult<[f64; 3]> {
    <[f64; 3]>::try_from(v).map_err(|_| {
        value_error(CoreError::LengthMismatch {
            name,
            expected: 3,
            actual: v.len(),
        })
    })
}

fn geometry_of(tx: &[f64], rx: &[f64]) -> PyResult<Geometry> {
    Geometry::new(
        position("tx_position_m", tx)?,
        position("rx_position_m", rx)?,
    )
    .map_err(value_error)
}

/// The array's data in logical (row-major) order: borrowed if contiguous, copied otherwise.
fn data<'a, T: Element + Copy, D: Dimension>(a: &'a PyReadonlyArray<'_, T, D>) -> Cow<'a, [T]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

fn describe(obj: &Bound<'_, PyAny>) -> String {
    let dtype = obj
        .getattr("dtype")
        .map(|d| d.to_string())
        .unwrap_or_else(|_| obj.get_type().to_string());
    let ndim = obj
        .getattr("ndim")
        .map(|d| d.to_string())
        .unwrap_or_else(|_| "?".into());
    format!("dtype {dtype} with {ndim} dimension(s)")
}

/// A complex CIR array of either precision.
enum Cir<'py, D: Dimension> {
    C128(PyReadonlyArray<'py, Complex64, D>),
    C64(PyReadonlyArray<'py, Complex32, D>),
}

impl<'py, D: Dimension> Cir<'py, D> {
    /// `None` if `obj` is neither (wrong dtype or number of dimensions).
    fn extract(obj: &Bound<'py, PyAny>) -> Option<Self> {
        if let Ok(a) = obj.extract::<PyReadonlyArray<'py, Complex64, D>>() {
            return Some(Cir::C128(a));
        }
        obj.extract::<PyReadonlyArray<'py, Complex32, D>>()
            .ok()
            .map(Cir::C64)
    }
}

fn bad_cir(obj: &Bound<'_, PyAny>, name: &'static str, expected: &'static str) -> PyErr {
    value_error(CoreError::invalid(name, expected, describe(obj)))
}

fn upsample_rows<T: CirSample + Element>(
    py: Python<'_>,
    a: &PyReadonlyArray<'_, T, numpy::Ix2>,
    factor: usize,
) -> PyResult<Py<PyAny>> {
    let shape = a.shape();
    let (n, m) = (shape[0], shape[1]);
    let n_out = upsampled_len(m, factor).map_err(value_error)?;
    let input = data(a);
    let out = py
        .detach(|| {
            let mut out = vec![Complex64::new(0.0, 0.0); n * n_out];
            Upsampler::new()
                .upsample_rows_into(&input, m, factor, &mut out)
                .map(|_| out)
        })
        .map_err(value_error)?;
    Ok(PyArray1::from_vec(py, out)
        .reshape([n, n_out])?
        .into_any()
        .unbind())
}

fn upsample_one<T: CirSample + Element>(
    py: Python<'_>,
    a: &PyReadonlyArray1<'_, T>,
    factor: usize,
) -> PyResult<Py<PyAny>> {
    let input = data(a);
    let out = py
        .detach(|| Upsampler::new().upsample(&input, factor))
        .map_err(value_error)?;
    Ok(PyArray1::from_vec(py, out).into_any().unbind())
}

/// Natural cubic spline upsampling of one CIR (1-D) or of the rows of a 2-D array.
#[pyfunction]
fn upsample(py: Python<'_>, cir: &Bound<'_, PyAny>, factor: i64) -> PyResult<Py<PyAny>> {
    let factor = to_count("factor", factor)?;
    const EXPECTED: &str = "a complex128 (or complex64) array of 1 or 2 dimensions";
    if let Some(a) = Cir::<numpy::Ix1>::extract(cir) {
        return match a {
            Cir::C128(a) => upsample_one(py, &a, factor),
            Cir::C64(a) => upsample_one(py, &a, factor),
        };
    }
    if let Some(a) = Cir::<numpy::Ix2>::extract(cir) {
        return match a {
            Cir::C128(a) => upsample_rows(py, &a, factor),
            Cir::C64(a) => upsample_rows(py, &a, factor),
        };
    }
    Err(bad_cir(cir, "cir", EXPECTED))
}

/// CA-CFAR noise level of a magnitude (windows in cells).
#[pyfunction]
fn cfar_noise<'py>(
    py: Python<'py>,
    magnitude: PyReadonlyArray1<'py, f64>,
    guard_cells: i64,
    reference_cells: i64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let g = to_usize("guard_cells", guard_cells)?;
    let r = to_usize("reference_cells", reference_cells)?;
    let a = data(&magnitude);
    let out = py.detach(|| cfar::cfar_noise(&a, g, r));
    Ok(PyArray1::from_vec(py, out))
}

fn detections_dict<'py>(py: Python<'py>, det: Detections) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let index: Vec<i64> = det.index.iter().map(|&k| k as i64).collect();
    d.set_item("index", index.into_pyarray(py))?;
    d.set_item("position_bins", det.position_bins.into_pyarray(py))?;
    d.set_item("value", det.value.into_pyarray(py))?;
    d.set_item("amplitude", det.amplitude.into_pyarray(py))?;
    d.set_item("noise", det.noise.into_pyarray(py))?;
    d.set_item("snr_db", det.snr_db.into_pyarray(py))?;
    Ok(d)
}

/// CA-CFAR detection on an upsampled CIR.
#[pyfunction]
fn cfar_detect<'py>(
    py: Python<'py>,
    upsampled: PyReadonlyArray1<'py, Complex64>,
    factor: i64,
    guard_bins: i64,
    reference_bins: i64,
    threshold: f64,
    smoothing: i64,
) -> PyResult<Bound<'py, PyDict>> {
    let factor = to_count("factor", factor)?;
    let params = CfarParams {
        guard_bins: to_usize("guard_bins", guard_bins)?,
        reference_bins: to_usize("reference_bins", reference_bins)?,
        threshold,
        smoothing: to_count("smoothing", smoothing)?,
    };
    let u = data(&upsampled);
    let det = py
        .detach(|| cfar::cfar_detect(&u, factor, &params))
        .map_err(value_error)?;
    detections_dict(py, det)
}

/// LOS cell and refined position (bins) on the upsampled CIR's magnitude.
#[pyfunction]
fn find_los(
    py: Python<'_>,
    upsampled: PyReadonlyArray1<'_, Complex64>,
    factor: i64,
    fp_index: f64,
    before_bins: f64,
    after_bins: f64,
    relative_threshold: f64,
) -> PyResult<(i64, f64)> {
    let factor = to_count("factor", factor)?;
    let params = LosParams {
        before_bins,
        after_bins,
        relative_threshold,
    };
    let u = data(&upsampled);
    let (cell, pos) = py
        .detach(|| {
            let mut a = Vec::with_capacity(u.len());
            cfar::magnitude_into(&u, &mut a);
            peak::find_los(&a, factor, fp_index, &params)
        })
        .map_err(value_error)?;
    Ok((cell as i64, pos))
}

/// Mirror-image bistatic path `L(d)`, m.
#[pyfunction]
fn bistatic_path_m<'py>(
    py: Python<'py>,
    distance_m: PyReadonlyArray1<'py, f64>,
    tx_position_m: Vec<f64>,
    rx_position_m: Vec<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let g = geometry_of(&tx_position_m, &rx_position_m)?;
    let d = data(&distance_m);
    let out = py.detach(|| geometry::bistatic_path_m(&d, &g));
    Ok(PyArray1::from_vec(py, out))
}

/// Inverse of [`bistatic_path_m`]: distance `d(L)`, m.
#[pyfunction]
fn distance_from_path_m<'py>(
    py: Python<'py>,
    path_m: PyReadonlyArray1<'py, f64>,
    tx_position_m: Vec<f64>,
    rx_position_m: Vec<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let g = geometry_of(&tx_position_m, &rx_position_m)?;
    let l = data(&path_m);
    let out = py.detach(|| geometry::distance_from_path_m(&l, &g));
    Ok(PyArray1::from_vec(py, out))
}

/// Python's `repr` of every value (shortest round-trip text; rust/float_text.rs).
#[pyfunction]
fn float_repr(py: Python<'_>, values: PyReadonlyArray1<'_, f64>) -> Vec<String> {
    let v = data(&values);
    py.detach(|| v.iter().map(|&x| float_text::repr(x)).collect())
}

/// Sigmoid confidence of SNRs.
#[pyfunction]
fn confidence<'py>(
    py: Python<'py>,
    snr_db: PyReadonlyArray1<'py, f64>,
    slope_per_db: f64,
    midpoint_db: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let s = data(&snr_db);
    let out = py
        .detach(|| reliability::confidence(&s, slope_per_db, midpoint_db))
        .map_err(value_error)?;
    Ok(PyArray1::from_vec(py, out))
}

/// Constant-velocity prediction with already-scaled noise; returns new `(d, v)`.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn pf_predict<'py>(
    py: Python<'py>,
    d: PyReadonlyArray1<'py, f64>,
    v: PyReadonlyArray1<'py, f64>,
    dt_s: f64,
    eps_d: PyReadonlyArray1<'py, f64>,
    eps_v: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    let (d, v, ed, ev) = (data(&d), data(&v), data(&eps_d), data(&eps_v));
    let (d_out, v_out) = py
        .detach(|| {
            let mut d_out = d.into_owned();
            let mut v_out = v.into_owned();
            motion::predict(&mut d_out, &mut v_out, dt_s, &ed, &ev).map(|_| (d_out, v_out))
        })
        .map_err(value_error)?;
    Ok((PyArray1::from_vec(py, d_out), PyArray1::from_vec(py, v_out)))
}

/// Range log-likelihood per particle: `log sum_k pi_k f(z_k - d)` (`z_m` empty: zeros).
#[pyfunction]
fn pf_log_likelihood_range<'py>(
    py: Python<'py>,
    d: PyReadonlyArray1<'py, f64>,
    z_m: PyReadonlyArray1<'py, f64>,
    weights: PyReadonlyArray1<'py, f64>,
    range_std_m: f64,
    dof: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (d, z, w) = (data(&d), data(&z_m), data(&weights));
    let out = py
        .detach(|| likelihood::range_log_likelihood(&d, &z, &w, range_std_m, dof))
        .map_err(value_error)?;
    Ok(PyArray1::from_vec(py, out))
}

/// Wrapped-Gaussian phase-change log-likelihood per particle (0 where `prev_d` is NaN).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn pf_log_likelihood_phase<'py>(
    py: Python<'py>,
    d: PyReadonlyArray1<'py, f64>,
    prev_d: PyReadonlyArray1<'py, f64>,
    dphi_rad: f64,
    wavelength_m: f64,
    phase_std_rad: f64,
    tx_position_m: Vec<f64>,
    rx_position_m: Vec<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let g = geometry_of(&tx_position_m, &rx_position_m)?;
    let (d, p) = (data(&d), data(&prev_d));
    let out = py
        .detach(|| {
            likelihood::phase_log_likelihood(&d, &p, dphi_rad, wavelength_m, phase_std_rad, &g)
        })
        .map_err(value_error)?;
    Ok(PyArray1::from_vec(py, out))
}

/// Log-sum-exp normalisation: `(w, ESS)`.
#[pyfunction]
fn pf_normalize<'py>(
    py: Python<'py>,
    log_w: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
    let lw = data(&log_w);
    let (w, ess) = py.detach(|| weights::normalize(&lw)).map_err(value_error)?;
    Ok((PyArray1::from_vec(py, w), ess))
}

/// Systematic resampling indices for the uniform `u0` in [0, 1).
#[pyfunction]
fn pf_systematic_resample<'py>(
    py: Python<'py>,
    w: PyReadonlyArray1<'py, f64>,
    u0: f64,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let w = data(&w);
    let idx = py
        .detach(|| resample::systematic_resample(&w, u0))
        .map_err(value_error)?;
    Ok(PyArray1::from_vec(
        py,
        idx.into_iter().map(|i| i as i64).collect(),
    ))
}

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
        )
        .map_err(value_error)?;
        Ok(Self { inner })
    }

    /// Draws the particles around `distance_m` / `velocity_mps`.
    #[pyo3(signature = (distance_m, velocity_mps=0.0))]
    fn initialize(&mut self, py: Python<'_>, distance_m: f64, velocity_mps: f64) -> PyResult<()> {
        let pf = &mut self.inner;
        py.detach(|| pf.initialize(distance_m, velocity_mps))
            .map_err(value_error)
    }

    /// Constant-velocity prediction over `dt_s`.
    fn predict(&mut self, py: Python<'_>, dt_s: f64) -> PyResult<()> {
        let pf = &mut self.inner;
        py.detach(|| pf.predict(dt_s)).map_err(value_error)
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
            return Err(value_error(CoreError::invalid(
                "ranges_m",
                "a float or a 1-D float64 array",
                ranges_m.get_type().name()?,
            )));
        };
        let w: Vec<f64> = match &range_weights {
            Some(a) => data(a).into_owned(),
            None => vec![1.0; z.len()],
        };
        let pf = &mut self.inner;
        py.detach(|| pf.update_candidates(slot, &z, &w, dphi_rad))
            .map_err(value_error)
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

/// Streaming ranger: stages A-D over captures of several channels.
#[pyclass(name = "Ranger", module = "uwbphase._core")]
struct PyRanger {
    inner: Ranger,
}

/// Names of the values of one capture, in the order `Ranger.process` returns them (the keys of
/// `Ranger.process_batch`'s dict are the same).
const CAPTURE_FIELDS: [&str; 16] = [
    "t_s",
    "channel",
    "los_position_bins",
    "target_position_bins",
    "detected",
    "snr_db",
    "coarse_distance_m",
    "phase_rad",
    "dphi_rad",
    "confidence",
    "phase_used",
    "distance_m",
    "velocity_mps",
    "std_m",
    "ess",
    "resampled",
];

/// One capture's values as a tuple in [`CAPTURE_FIELDS`] order (a tuple, not a dict: the
/// streaming call is made 125 times a second, and a tuple costs no key strings or hashing).
fn capture_tuple<'py>(py: Python<'py>, o: &CaptureOutput) -> PyResult<Bound<'py, PyTuple>> {
    let items = [
        o.t_s.into_bound_py_any(py)?,
        o.channel.into_bound_py_any(py)?,
        o.los_position_bins.into_bound_py_any(py)?,
        o.target_position_bins.into_bound_py_any(py)?,
        o.detected.into_bound_py_any(py)?,
        o.snr_db.into_bound_py_any(py)?,
        o.coarse_distance_m.into_bound_py_any(py)?,
        o.phase_rad.into_bound_py_any(py)?,
        o.dphi_rad.into_bound_py_any(py)?,
        o.confidence.into_bound_py_any(py)?,
        o.phase_used.into_bound_py_any(py)?,
        o.distance_m.into_bound_py_any(py)?,
        o.velocity_mps.into_bound_py_any(py)?,
        o.std_m.into_bound_py_any(py)?,
        o.ess.into_bound_py_any(py)?,
        o.resampled.into_bound_py_any(py)?,
    ];
    PyTuple::new(py, items)
}

fn batch_dict(py: Python<'_>, o: BatchOutput) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", o.t_s.into_pyarray(py))?;
    d.set_item("channel", o.channel.into_pyarray(py))?;
    d.set_item("los_position_bins", o.los_position_bins.into_pyarray(py))?;
    d.set_item(
        "target_position_bins",
        o.target_position_bins.into_pyarray(py),
    )?;
    d.set_item("detected", o.detected.into_pyarray(py))?;
    d.set_item("snr_db", o.snr_db.into_pyarray(py))?;
    d.set_item("coarse_distance_m", o.coarse_distance_m.into_pyarray(py))?;
    d.set_item("phase_rad", o.phase_rad.into_pyarray(py))?;
    d.set_item("dphi_rad", o.dphi_rad.into_pyarray(py))?;
    d.set_item("confidence", o.confidence.into_pyarray(py))?;
    d.set_item("phase_used", o.phase_used.into_pyarray(py))?;
    d.set_item("distance_m", o.distance_m.into_pyarray(py))?;
    d.set_item("velocity_mps", o.velocity_mps.into_pyarray(py))?;
    d.set_item("std_m", o.std_m.into_pyarray(py))?;
    d.set_item("ess", o.ess.into_pyarray(py))?;
    d.set_item("resampled", o.resampled.into_pyarray(py))?;
    Ok(d)
}

fn run_batch<T: CirSample + Element>(
    py: Python<'_>,
    ranger: &mut Ranger,
    cir: &PyReadonlyArray2<'_, T>,
    fp: &[f64],
    ch: &[u8],
    t: &[f64],
) -> PyResult<BatchOutput> {
    let m = cir.shape()[1];
    let rows = data(cir);
    py.detach(|| ranger.process_batch(&rows, m, fp, ch, t))
        .map_err(value_error)
}

#[pymethods]
impl PyRanger {
    #[new]
    #[pyo3(signature = (channels, center_frequencies_hz, tx_position_m, rx_position_m,
        cir_sample_period_s, stages, *, upsample_factor, cfar_guard_bins, cfar_reference_bins,
        cfar_threshold, cfar_smoothing, los_before_bins, los_after_bins, los_relative_threshold,
        los_exclusion_bins, max_distance_m, confidence_slope_per_db, confidence_midpoint_db,
        confidence_threshold, n_particles, range_std_m, phase_std_rad, process_std_m,
        process_std_mps, init_std_m, init_std_mps, ess_threshold, process_noise_ref_dt_s,
        range_dof, range_candidates, offset_std_m, init_window_s, phase_association_gate_m,
        phase_continuity_bins, seed))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        channels: Vec<i64>,
        center_frequencies_hz: Vec<f64>,
        tx_position_m: Vec<f64>,
        rx_position_m: Vec<f64>,
        cir_sample_period_s: f64,
        stages: &str,
        upsample_factor: i64,
        cfar_guard_bins: i64,
        cfar_reference_bins: i64,
        cfar_threshold: f64,
        cfar_smoothing: i64,
        los_before_bins: f64,
        los_after_bins: f64,
        los_relative_threshold: f64,
        los_exclusion_bins: f64,
        max_distance_m: f64,
        confidence_slope_per_db: Vec<f64>,
        confidence_midpoint_db: Vec<f64>,
        confidence_threshold: f64,
        n_particles: i64,
        range_std_m: f64,
        phase_std_rad: f64,
        process_std_m: f64,
        process_std_mps: f64,
        init_std_m: f64,
        init_std_mps: f64,
        ess_threshold: f64,
        process_noise_ref_dt_s: f64,
        range_dof: f64,
        range_candidates: i64,
        offset_std_m: f64,
        init_window_s: f64,
        phase_association_gate_m: f64,
        phase_continuity_bins: f64,
        seed: i128,
    ) -> PyResult<Self> {
        let channels = channels
            .into_iter()
            .map(to_channel)
            .collect::<PyResult<Vec<u8>>>()?;
        let params = RangerParams {
            upsample_factor: to_count("upsample_factor", upsample_factor)?,
            cfar: CfarParams {
                guard_bins: to_usize("cfar_guard_bins", cfar_guard_bins)?,
                reference_bins: to_usize("cfar_reference_bins", cfar_reference_bins)?,
                threshold: cfar_threshold,
                smoothing: to_count("cfar_smoothing", cfar_smoothing)?,
            },
            los: LosParams {
                before_bins: los_before_bins,
                after_bins: los_after_bins,
                relative_threshold: los_relative_threshold,
            },
            los_exclusion_bins,
            max_distance_m,
            confidence_slope_per_db,
            confidence_midpoint_db,
            confidence_threshold,
            n_particles: to_count("n_particles", n_particles)?,
            filter: FilterParams {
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
            },
            range_candidates: to_count("range_candidates", range_candidates)?,
            init_window_s,
            phase_association_gate_m,
            phase_continuity_bins,
        };
        let inner = Ranger::new(
            &channels,
            &center_frequencies_hz,
            position("tx_position_m", &tx_position_m)?,
            position("rx_position_m", &rx_position_m)?,
            cir_sample_period_s,
            Stages::parse(stages).map_err(value_error)?,
            params,
            to_u64_seed(seed)?,
        )
        .map_err(value_error)?;
        Ok(Self { inner })
    }

    /// Processes one capture (complex64 or complex128 CIR); returns its values as a tuple in
    /// `CAPTURE_FIELDS` order.
    fn process<'py>(
        &mut self,
        py: Python<'py>,
        cir: &Bound<'py, PyAny>,
        fp_index: f64,
        channel: i64,
        t_s: f64,
    ) -> PyResult<Bound<'py, PyTuple>> {
        const EXPECTED: &str = "a 1-D complex64 or complex128 array";
        let channel = to_channel(channel)?;
        let ranger = &mut self.inner;
        let out = match Cir::<numpy::Ix1>::extract(cir) {
            Some(Cir::C128(a)) => {
                let s = data(&a);
                py.detach(|| ranger.process(&s, fp_index, channel, t_s))
            }
            Some(Cir::C64(a)) => {
                let s = data(&a);
                py.detach(|| ranger.process(&s, fp_index, channel, t_s))
            }
            None => return Err(bad_cir(cir, "cir", EXPECTED)),
        }
        .map_err(value_error)?;
        capture_tuple(py, &out)
    }

    /// Processes `n` captures in Rust with the GIL released; returns a dict of arrays.
    fn process_batch<'py>(
        &mut self,
        py: Python<'py>,
        cir: &Bound<'py, PyAny>,
        fp_index: PyReadonlyArray1<'py, f64>,
        channel: PyReadonlyArray1<'py, u8>,
        t_s: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        const EXPECTED: &str = "a 2-D complex64 or complex128 array [n, m]";
        let (fp, ch, t) = (data(&fp_index), data(&channel), data(&t_s));
        let ranger = &mut self.inner;
        let out = match Cir::<numpy::Ix2>::extract(cir) {
            Some(Cir::C64(a)) => run_batch(py, ranger, &a, &fp, &ch, &t)?,
            Some(Cir::C128(a)) => run_batch(py, ranger, &a, &fp, &ch, &t)?,
            None => return Err(bad_cir(cir, "cir", EXPECTED)),
        };
        batch_dict(py, out)
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SPEED_OF_LIGHT_AIR_MPS", SPEED_OF_LIGHT_AIR_MPS)?;
    m.add("CAPTURE_FIELDS", PyTuple::new(m.py(), CAPTURE_FIELDS)?)?;
    m.add_function(wrap_pyfunction!(upsample, m)?)?;
    m.add_function(wrap_pyfunction!(float_repr, m)?)?;
    m.add_function(wrap_pyfunction!(cfar_noise, m)?)?;
    m.add_function(wrap_pyfunction!(cfar_detect, m)?)?;
    m.add_function(wrap_pyfunction!(find_los, m)?)?;
    m.add_function(wrap_pyfunction!(bistatic_path_m, m)?)?;
    m.add_function(wrap_pyfunction!(distance_from_path_m, m)?)?;
    m.add_function(wrap_pyfunction!(confidence, m)?)?;
    m.add_function(wrap_pyfunction!(pf_predict, m)?)?;
    m.add_function(wrap_pyfunction!(pf_log_likelihood_range, m)?)?;
    m.add_function(wrap_pyfunction!(pf_log_likelihood_phase, m)?)?;
    m.add_function(wrap_pyfunction!(pf_normalize, m)?)?;
    m.add_function(wrap_pyfunction!(pf_systematic_resample, m)?)?;
    m.add_class::<PyParticleFilter>()?;
    m.add_class::<PyRanger>()?;
    wire::register(m)?;
    Ok(())
}
