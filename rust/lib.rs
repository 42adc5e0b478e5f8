//! Compiled core of `uwbphase`: phase-based bistatic UWB radar ranging.
//!
//! The crate knows nothing about Python. Every kernel is a plain function or struct over
//! slices and returns [`CoreError`] on invalid input (it never panics on user input). The
//! pyo3 seam lives in `py.rs` and `py/`, compiled only with the `python` feature; [`math`] holds
//! the scalar maths the kernels share.
//!
//! Stages (see `docs/architecture.md`):
//! - A: [`spline`] upsampling, [`cfar`] detection, [`peak`] LOS search, [`geometry`] coarse range
//! - B: LOS-referenced phase (in [`pipeline`])
//! - C: [`reliability`] sigmoid confidence
//! - D: [`filter`] particle filter
//!
//! [`pipeline::Ranger`] runs one capture through the stages; [`wire`] decodes captures as a
//! device sends them (wire format v1, `docs/wire-format.md`).

pub mod cfar;
pub mod filter;
pub mod float_text;
pub mod geometry;
pub mod isa;
#[cfg(unix)]
pub mod live;
pub mod math;
pub mod peak;
pub mod pipeline;
pub mod reliability;
pub mod spline;
#[cfg(test)]
mod testing;
pub mod wire;

#[cfg(feature = "python")]
mod py;

use std::fmt;

pub use math::wrap_rad;
pub use num_complex::{Complex32, Complex64};

/// Speed of light in air (refractive index 1.0003), m/s: `c_air = c_0 / 1.0003`.
pub const SPEED_OF_LIGHT_AIR_MPS: f64 = 299_792_458.0 / 1.0003;

/// Invalid input to a kernel. The message names the argument, what was expected and what was
/// given.
#[derive(Debug, Clone, PartialEq)]
pub enum CoreError {
    /// An argument is out of its valid domain.
    InvalidArgument {
        name: &'static str,
        expected: String,
        actual: String,
    },
    /// Two arguments that must have matching lengths do not.
    LengthMismatch {
        name: &'static str,
        expected: usize,
        actual: usize,
    },
    /// A method was called in a state that does not allow it (e.g. filter not initialised).
    InvalidState(String),
}

impl CoreError {
    pub(crate) fn invalid(
        name: &'static str,
        expected: impl Into<String>,
        actual: impl fmt::Display,
    ) -> Self {
        CoreError::InvalidArgument {
            name,
            expected: expected.into(),
            actual: actual.to_string(),
        }
    }
}

impl fmt::Display for CoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CoreError::InvalidArgument {
                name,
                expected,
                actual,
            } => write!(f, "{name}: expected {expected}, got {actual}"),
            CoreError::LengthMismatch {
                name,
                expected,
                actual,
            } => write!(f, "{name}: expected length {expected}, got length {actual}"),
            CoreError::InvalidState(msg) => f.write_str(msg),
        }
    }
}

impl std::error::Error for CoreError {}

/// Result type of the core.
pub type CoreResult<T> = Result<T, CoreError>;

/// A complex CIR sample type accepted by the kernels (complex64 and complex128 in numpy terms);
/// all maths is done in f64.
pub trait CirSample: Copy + Send + Sync {
    fn to_c64(self) -> Complex64;
}

impl CirSample for Complex64 {
    #[inline(always)]
    fn to_c64(self) -> Complex64 {
        self
    }
}

impl CirSample for Complex32 {
    #[inline(always)]
    fn to_c64(self) -> Complex64 {
        Complex64::new(f64::from(self.re), f64::from(self.im))
    }
}

/// Checks that `value` is finite.
pub(crate) fn check_finite(name: &'static str, value: f64) -> CoreResult<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(CoreError::invalid(name, "a finite number", value))
    }
}

/// Checks that `value` is finite and > 0.
pub(crate) fn check_positive(name: &'static str, value: f64) -> CoreResult<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CoreError::invalid(name, "a finite number > 0", value))
    }
}

/// Checks that `value` is finite and >= 0.
pub(crate) fn check_non_negative(name: &'static str, value: f64) -> CoreResult<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CoreError::invalid(name, "a finite number >= 0", value))
    }
}

/// Checks that two lengths agree.
pub(crate) fn check_len(name: &'static str, expected: usize, actual: usize) -> CoreResult<()> {
    if expected == actual {
        Ok(())
    } else {
        Err(CoreError::LengthMismatch {
            name,
            expected,
            actual,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_messages_name_expected_and_actual() {
        let e = CoreError::invalid("factor", "an integer >= 1", 0);
        assert_eq!(e.to_string(), "factor: expected an integer >= 1, got 0");
        let e = CoreError::LengthMismatch {
            name: "v",
            expected: 3,
            actual: 2,
        };
        assert_eq!(e.to_string(), "v: expected length 3, got length 2");
    }
}
