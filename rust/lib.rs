//! Compiled core of `uwbphase`: phase-based bistatic UWB radar ranging.
//!
//! The crate knows nothing about Python. Every kernel is a plain function or struct over
//! slices and returns [`CoreError`] on invalid input (it never panics on user input). The
//! pyo3 seam lives in `py.rs`, compiled only with the `python` feature.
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
pub mod peak;
pub mod pipeline;
pub mod reliability;
pub mod spline;
pub mod wire;

#[cfg(feature = "python")]
mod py;

use std::fmt;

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

/// `1.5 * 2^52`: `(x + ROUND_MAGIC) - ROUND_MAGIC` rounds `x` to the nearest integer (half to
/// even) for `|x| < 2^51`, and the integer sits in the low mantissa bits of `x + ROUND_MAGIC`.
pub(crate) const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// fdlibm's split `ln 2 = LN2_HI + LN2_LO`, `LN2_HI` with 32 trailing zero bits (so `k LN2_HI`
/// is exact for the exponents of an `f64`).
pub(crate) const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
/// See [`LN2_HI`].
pub(crate) const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

/// Wraps an angle to (-pi, pi]: `wrap(x) = x - 2 pi round(x / 2 pi)`, then the edge -pi -> pi.
///
/// Branch-free (selects only) and vectorisable with plain SSE2: the rounding uses the
/// `1.5 * 2^52` magic constant (round half to even), exact for |x| < 2^51 * 2 pi; NaN propagates.
#[inline(always)]
pub fn wrap_rad(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    // k = round(x / 2 pi)
    let k = (x * (1.0 / TAU) + ROUND_MAGIC) - ROUND_MAGIC;
    // r = x - 2 pi k, in [-pi, pi] up to rounding
    let r = x - TAU * k;
    let r = if r > PI { r - TAU } else { r };
    if r <= -PI {
        r + TAU
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_maps_into_half_open_interval() {
        for &x in &[0.0, 1.0, -1.0, 3.0, -3.0, 7.0, -7.0, 100.0, -100.0, 1e6] {
            let r = wrap_rad(x);
            assert!(r > -PI && r <= PI, "{x} -> {r}");
            let k = (x - r) / (2.0 * PI);
            assert!((k - k.round()).abs() < 1e-9, "{x} -> {r}");
        }
        assert_eq!(wrap_rad(PI), PI);
        assert_eq!(wrap_rad(-PI), PI);
        assert!(wrap_rad(f64::NAN).is_nan());
    }

    #[test]
    fn wrap_near_plus_minus_pi() {
        let e = 1e-9;
        assert!((wrap_rad(PI - e) - (PI - e)).abs() < 1e-12);
        assert!((wrap_rad(PI + e) - (-PI + e)).abs() < 1e-12);
        assert!((wrap_rad(-PI + e) - (-PI + e)).abs() < 1e-12);
        assert!((wrap_rad(-PI - e) - (PI - e)).abs() < 1e-12);
        assert!((wrap_rad(3.0 * PI - e) - (PI - e)).abs() < 1e-9);
    }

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
