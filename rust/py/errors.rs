//! Errors mapped once: every [`CoreError`] raises `uwbphase.errors.InputError`.
//!
//! The class is imported from `python/uwbphase/errors.py` (not created here), so the exception a
//! binding raises *is* the package's hierarchy: `except uwbphase.InputError`,
//! `except uwbphase.UwbPhaseError` and (InputError derives from it) `except ValueError` all catch
//! it. With this `From`, a binding turns a core error into a Python one with `?`.

use pyo3::prelude::*;

use crate::CoreError;

pyo3::import_exception!(uwbphase.errors, InputError);

impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> PyErr {
        // every CoreError is a bad argument (value, length) or a call in the wrong state: the
        // caller's input either way, with the core's "<name>: expected ..., got ..." message
        InputError::new_err(e.to_string())
    }
}

/// Imports the error classes when `_core` loads, so that a broken install fails at import
/// rather than at the first error.
pub(super) fn resolve(py: Python<'_>) {
    let _ = py.get_type::<InputError>();
}
