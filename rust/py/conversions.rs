//! Python values to core arguments: integers to counts, lists to positions, numpy arrays to
//! slices (borrowed when contiguous), CIR arrays of either precision.

use std::borrow::Cow;

use numpy::ndarray::Dimension;
use numpy::{Complex32, Complex64, Element, PyReadonlyArray};
use pyo3::prelude::*;

use crate::geometry::Geometry;
use crate::CoreError;

/// A core "expected ..., got ..." error as the Python exception it raises (errors.rs).
fn invalid(name: &'static str, expected: &str, actual: impl std::fmt::Display) -> PyErr {
    CoreError::invalid(name, expected, actual).into()
}

pub(super) fn to_usize(name: &'static str, value: i64) -> PyResult<usize> {
    usize::try_from(value).map_err(|_| invalid(name, "an integer >= 0", value))
}

/// A count that must be at least 1 (factor, smoothing, number of particles).
pub(super) fn to_count(name: &'static str, value: i64) -> PyResult<usize> {
    match usize::try_from(value) {
        Ok(v) if v >= 1 => Ok(v),
        _ => Err(invalid(name, "an integer >= 1", value)),
    }
}

pub(super) fn to_u64_seed(seed: i128) -> PyResult<u64> {
    u64::try_from(seed).map_err(|_| invalid("seed", "an integer in [0, 2**64)", seed))
}

pub(super) fn to_channel(value: i64) -> PyResult<u8> {
    u8::try_from(value).map_err(|_| invalid("channel", "a channel number in [0, 255]", value))
}

pub(super) fn position(name: &'static str, v: &[f64]) -> PyResult<[f64; 3]> {
    <[f64; 3]>::try_from(v).map_err(|_| {
        CoreError::LengthMismatch {
            name,
            expected: 3,
            actual: v.len(),
        }
        .into()
    })
}

pub(super) fn geometry_of(tx: &[f64], rx: &[f64]) -> PyResult<Geometry> {
    Ok(Geometry::new(
        position("tx_position_m", tx)?,
        position("rx_position_m", rx)?,
    )?)
}

/// The array's data in logical (row-major) order: borrowed if contiguous, copied otherwise.
pub(super) fn data<'a, T: Element + Copy, D: Dimension>(
    a: &'a PyReadonlyArray<'_, T, D>,
) -> Cow<'a, [T]> {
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
pub(super) enum Cir<'py, D: Dimension> {
    C128(PyReadonlyArray<'py, Complex64, D>),
    C64(PyReadonlyArray<'py, Complex32, D>),
}

impl<'py, D: Dimension> Cir<'py, D> {
    /// `None` if `obj` is neither (wrong dtype or number of dimensions).
    pub(super) fn extract(obj: &Bound<'py, PyAny>) -> Option<Self> {
        if let Ok(a) = obj.extract::<PyReadonlyArray<'py, Complex64, D>>() {
            return Some(Cir::C128(a));
        }
        obj.extract::<PyReadonlyArray<'py, Complex32, D>>()
            .ok()
            .map(Cir::C64)
    }
}

pub(super) fn bad_cir(obj: &Bound<'_, PyAny>, name: &'static str, expected: &'static str) -> PyErr {
    invalid(name, expected, describe(obj))
}
