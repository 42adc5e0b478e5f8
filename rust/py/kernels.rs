//! Stage A and C kernels the package calls: upsampling, CFAR detection, LOS search,
//! confidence, and the track CSV's float text.

use numpy::{
    Complex64, Element, IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray, PyReadonlyArray1,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::conversions::{bad_cir, data, to_count, to_usize, Cir};
use crate::cfar::{self, CfarParams, Detections};
use crate::peak::{self, LosParams};
use crate::spline::{upsampled_len, Upsampler};
use crate::{float_text, reliability, CirSample};

fn upsample_rows<T: CirSample + Element>(
    py: Python<'_>,
    a: &PyReadonlyArray<'_, T, numpy::Ix2>,
    factor: usize,
) -> PyResult<Py<PyAny>> {
    let shape = a.shape();
    let (n, m) = (shape[0], shape[1]);
    let n_out = upsampled_len(m, factor)?;
    let input = data(a);
    let out = py.detach(|| {
        let mut out = vec![Complex64::new(0.0, 0.0); n * n_out];
        Upsampler::new()
            .upsample_rows_into(&input, m, factor, &mut out)
            .map(|_| out)
    })?;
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
    let out = py.detach(|| Upsampler::new().upsample(&input, factor))?;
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
    let det = py.detach(|| cfar::cfar_detect(&u, factor, &params))?;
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
        ..LosParams::default()
    };
    let u = data(&upsampled);
    let (cell, pos) = py.detach(|| {
        let mut a = Vec::with_capacity(u.len());
        cfar::magnitude_into(&u, &mut a);
        peak::find_los(&a, factor, fp_index, &params)
    })?;
    Ok((cell as i64, pos))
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
    let out = py.detach(|| reliability::confidence(&s, slope_per_db, midpoint_db))?;
    Ok(PyArray1::from_vec(py, out))
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(upsample, m)?)?;
    m.add_function(wrap_pyfunction!(float_repr, m)?)?;
    m.add_function(wrap_pyfunction!(cfar_detect, m)?)?;
    m.add_function(wrap_pyfunction!(find_los, m)?)?;
    m.add_function(wrap_pyfunction!(confidence, m)?)?;
    Ok(())
}
