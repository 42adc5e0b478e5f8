//! The hot loops' instruction-set path (rust/isa.rs) seen from Python.

use pyo3::prelude::*;

use crate::isa::Isa;

/// The path this process runs ("baseline", "avx2" or "avx512"): the best the CPU has, or the
/// one `UWBPHASE_ISA` names (read once); InputError if it names a path this CPU lacks.
#[pyfunction]
fn isa() -> PyResult<&'static str> {
    Isa::selected()
        .map(Isa::name)
        // a CoreError: InputError (py/errors.rs)
        .map_err(PyErr::from)
}

/// The paths this CPU can run, most portable first.
#[pyfunction]
fn available_isas() -> Vec<&'static str> {
    Isa::available().map(Isa::name).collect()
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(isa, m)?)?;
    m.add_function(wrap_pyfunction!(available_isas, m)?)?;
    Ok(())
}
