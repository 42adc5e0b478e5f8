//! The pyo3 seam: the only code that knows about Python (feature `python`), split by area.
//!
//! Every binding borrows the numpy arrays (no copy when contiguous, a copy otherwise),
//! releases the GIL around the work (`py.detach`), calls the core and returns numpy arrays.
//! A [`crate::CoreError`] raises `uwbphase.errors.InputError` (py/errors.rs) with the core's
//! "expected ..., got ..." message.
//!
//! This file only declares the areas and registers them: one `mod` line and one call each.

mod conversions;
mod errors;
mod filter;
mod isa;
mod kernels;
#[cfg(unix)]
mod live;
mod ranger;
mod ranger_params;
mod testing;
mod wire;

use pyo3::prelude::*;

use crate::SPEED_OF_LIGHT_AIR_MPS;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::resolve(m.py());
    m.add("SPEED_OF_LIGHT_AIR_MPS", SPEED_OF_LIGHT_AIR_MPS)?;
    kernels::register(m)?;
    #[cfg(unix)]
    live::register(m)?;
    filter::register(m)?;
    isa::register(m)?;
    ranger::register(m)?;
    testing::register(m)?;
    wire::register(m)?;
    Ok(())
}
