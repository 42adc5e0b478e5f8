//! `uwbphase._core._testing`: kernels exported only so that the tests can compare them with the
//! numpy reference one by one (the package itself reaches them through `Ranger` and
//! `ParticleFilter`). Private: not part of the API, no stability promise.

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use super::conversions::{data, position, to_usize};
use crate::cfar;
use crate::filter::{likelihood, motion, resample, weights};
use crate::geometry::{self, Geometry};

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

/// The geometry with the target plane's normal (None: +x, the plane perpendicular to x).
fn geometry_with(tx: &[f64], rx: &[f64], normal: Option<Vec<f64>>) -> PyResult<Geometry> {
    let n = match normal {
        Some(n) => position("target_normal", &n)?,
        None => [1.0, 0.0, 0.0],
    };
    Ok(Geometry::with_normal(
        position("tx_position_m", tx)?,
        position("rx_position_m", rx)?,
        n,
    )?)
}

/// Mirror-image bistatic path `L(d)`, m, for the plane `n . p = d` (default `n = +x`).
#[pyfunction]
#[pyo3(signature = (distance_m, tx_position_m, rx_position_m, target_normal=None))]
fn bistatic_path_m<'py>(
    py: Python<'py>,
    distance_m: PyReadonlyArray1<'py, f64>,
    tx_position_m: Vec<f64>,
    rx_position_m: Vec<f64>,
    target_normal: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let g = geometry_with(&tx_position_m, &rx_position_m, target_normal)?;
    let d = data(&distance_m);
    let out = py.detach(|| geometry::bistatic_path_m(&d, &g))?;
    Ok(PyArray1::from_vec(py, out))
}

/// Inverse of [`bistatic_path_m`]: distance `d(L)`, m.
#[pyfunction]
#[pyo3(signature = (path_m, tx_position_m, rx_position_m, target_normal=None))]
fn distance_from_path_m<'py>(
    py: Python<'py>,
    path_m: PyReadonlyArray1<'py, f64>,
    tx_position_m: Vec<f64>,
    rx_position_m: Vec<f64>,
    target_normal: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let g = geometry_with(&tx_position_m, &rx_position_m, target_normal)?;
    let l = data(&path_m);
    let out = py.detach(|| geometry::distance_from_path_m(&l, &g));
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
    let (d_out, v_out) = py.detach(|| {
        let mut d_out = d.into_owned();
        let mut v_out = v.into_owned();
        motion::predict(&mut d_out, &mut v_out, dt_s, &ed, &ev).map(|_| (d_out, v_out))
    })?;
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
    let out = py.detach(|| likelihood::range_log_likelihood(&d, &z, &w, range_std_m, dof))?;
    Ok(PyArray1::from_vec(py, out))
}

/// Wrapped-Gaussian phase-change log-likelihood per particle (0 where `prev_d` is NaN), for
/// the plane `n . p = d` (default `n = +x`).
#[pyfunction]
#[pyo3(signature = (d, prev_d, dphi_rad, wavelength_m, phase_std_rad, tx_position_m,
    rx_position_m, target_normal=None))]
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
    target_normal: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let g = geometry_with(&tx_position_m, &rx_position_m, target_normal)?;
    let (d, p) = (data(&d), data(&prev_d));
    let out = py.detach(|| {
        likelihood::phase_log_likelihood(&d, &p, dphi_rad, wavelength_m, phase_std_rad, &g)
    })?;
    Ok(PyArray1::from_vec(py, out))
}

/// Log-sum-exp normalisation: `(w, ESS)`.
#[pyfunction]
fn pf_normalize<'py>(
    py: Python<'py>,
    log_w: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
    let lw = data(&log_w);
    let (w, ess) = py.detach(|| weights::normalize(&lw))?;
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
    let idx = py.detach(|| resample::systematic_resample(&w, u0))?;
    Ok(PyArray1::from_vec(
        py,
        idx.into_iter().map(|i| i as i64).collect(),
    ))
}

/// Adds `_testing` to `parent` (and to `sys.modules`, so `import uwbphase._core._testing`
/// works as well as `from uwbphase._core import _testing`).
pub(super) fn register(parent: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = parent.py();
    let m = PyModule::new(py, "_testing")?;
    m.add_function(wrap_pyfunction!(cfar_noise, &m)?)?;
    m.add_function(wrap_pyfunction!(bistatic_path_m, &m)?)?;
    m.add_function(wrap_pyfunction!(distance_from_path_m, &m)?)?;
    m.add_function(wrap_pyfunction!(pf_predict, &m)?)?;
    m.add_function(wrap_pyfunction!(pf_log_likelihood_range, &m)?)?;
    m.add_function(wrap_pyfunction!(pf_log_likelihood_phase, &m)?)?;
    m.add_function(wrap_pyfunction!(pf_normalize, &m)?)?;
    m.add_function(wrap_pyfunction!(pf_systematic_resample, &m)?)?;
    // an attribute, not in `__all__`: private, like its name
    parent.setattr("_testing", &m)?;
    py.import("sys")?
        .getattr("modules")?
        .set_item("uwbphase._core._testing", &m)?;
    Ok(())
}
