//! Instruction-set paths of the hot loops, and the one place that dispatches to them.
//!
//! Every hot loop is written once, as portable Rust over fixed-width lane arrays and
//! branch-free selects that LLVM vectorises for whatever the target's baseline is (SSE2 on
//! x86-64, NEON on aarch64). On x86-64 the same source is compiled twice more, with AVX2 and
//! with AVX-512F enabled, and [`Isa::run`] picks one copy at run time. The copies execute the
//! same IEEE operations in the same order (no fused multiply-add: Rust never contracts
//! `a * b + c`), so every path gives the same bits; what can differ between machines is only
//! the platform's libm, which the hot loops do not call.
//!
//! Exceptions to "written once", all for the x86-64 baseline and each tested against the
//! portable form: SSE2 variants of the normal generator's integer steps (rust/filter/normal.rs;
//! SSE2 has no 64-bit rotation) and of resampling's running maximum (rust/filter/resample.rs;
//! no unsigned 32-bit maximum), where LLVM keeps the portable loops scalar; and the weights'
//! exponential, the Student-t range term and the Box-Muller logarithm computed several
//! vectors side by side (`*_lanes` in rust/math.rs, rust/filter/likelihood.rs and normal.rs:
//! the same operations per lane), which hides their polynomials' latency on two-lane SSE2
//! (the Box-Muller form was slower on AVX-512; the others were not tried on the wider paths).
//!
//! The path is chosen once per process ([`Isa::selected`]): the best this CPU has, or the one
//! named by the environment variable `UWBPHASE_ISA` (`baseline`, `avx2`, `avx512`, or `auto`).
//! Naming a path this CPU lacks, or an unknown one, is an error (every filter construction
//! reports it), not a silent fallback: a benchmark or a test that asked for a path must not
//! quietly measure another.

use crate::{CoreError, CoreResult};
use std::sync::OnceLock;

/// Environment variable that selects the path.
pub const ENV_VAR: &str = "UWBPHASE_ISA";

/// An instruction-set path of the hot loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Isa {
    /// The target's baseline (x86-64: SSE2; aarch64: NEON), portable Rust vectorised by LLVM.
    Baseline,
    /// x86-64 with AVX2 (four `f64` lanes).
    Avx2,
    /// x86-64 with AVX-512F (eight `f64` lanes).
    Avx512,
}

/// One hot loop with its operands, run by [`Isa::run`] on the chosen path.
///
/// Implementations mark `run` `#[inline(always)]`, so that its body is compiled into each of
/// the instruction-set copies of the dispatcher rather than called from them.
pub trait Kernel {
    /// What the loop returns.
    type Output;
    /// The loop.
    fn run(self) -> Self::Output;
}

impl Isa {
    /// Every path, from the most portable to the widest.
    pub const ALL: [Isa; 3] = [Isa::Baseline, Isa::Avx2, Isa::Avx512];

    /// The name used by `UWBPHASE_ISA` and reported by `uwbphase bench`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// True if the running CPU can execute this path.
    pub fn is_available(self) -> bool {
        match self {
            Isa::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => false,
        }
    }

    /// The paths this CPU can execute, most portable first.
    pub fn available() -> impl Iterator<Item = Isa> {
        Self::ALL.into_iter().filter(|isa| isa.is_available())
    }

    /// The widest path this CPU can execute.
    pub fn best() -> Isa {
        Self::available().last().unwrap_or(Isa::Baseline)
    }

    /// The path named by a value of `UWBPHASE_ISA` (`None`, empty or `auto`: [`best`]).
    ///
    /// [`best`]: Isa::best
    pub fn from_setting(value: Option<&str>) -> CoreResult<Isa> {
        let text = value.map(str::trim).unwrap_or("");
        if text.is_empty() || text.eq_ignore_ascii_case("auto") {
            return Ok(Self::best());
        }
        let names: Vec<&str> = Self::available().map(Isa::name).collect();
        let expected = format!(
            "auto or a path this CPU has ({}; avx2/avx512 only on x86-64 CPUs with them)",
            names.join(", ")
        );
        match Self::ALL
            .into_iter()
            .find(|isa| isa.name().eq_ignore_ascii_case(text))
        {
            Some(isa) if isa.is_available() => Ok(isa),
            _ => Err(CoreError::invalid(ENV_VAR, expected, format!("{text:?}"))),
        }
    }

    /// The process's path: `UWBPHASE_ISA` read once, at the first call.
    pub fn selected() -> CoreResult<Isa> {
        static SELECTED: OnceLock<CoreResult<Isa>> = OnceLock::new();
        SELECTED
            .get_or_init(|| {
                let value = std::env::var(ENV_VAR).ok();
                Self::from_setting(value.as_deref())
            })
            .clone()
    }

    /// Runs `kernel` compiled for this path. A path the CPU lacks runs the baseline instead
    /// (never reached through [`selected`](Isa::selected), which only yields available paths).
    #[inline]
    pub fn run<K: Kernel>(self, kernel: K) -> K::Output {
        #[cfg(target_arch = "x86_64")]
        match self {
            // SAFETY: the running CPU supports AVX-512F (checked in the guard).
            Isa::Avx512 if self.is_available() => return unsafe { run_avx512(kernel) },
            // SAFETY: the running CPU supports AVX2 (checked in the guard).
            Isa::Avx2 if self.is_available() => return unsafe { run_avx2(kernel) },
            _ => {}
        }
        kernel.run()
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// [`Kernel::run`] compiled for AVX2 (its body is inlined here).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}

/// [`Kernel::run`] compiled for AVX-512F (its body is inlined here).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn run_avx512<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_name_available_paths_only() {
        assert_eq!(Isa::from_setting(None).unwrap(), Isa::best());
        assert_eq!(Isa::from_setting(Some("")).unwrap(), Isa::best());
        assert_eq!(Isa::from_setting(Some(" AUTO ")).unwrap(), Isa::best());
        assert_eq!(Isa::from_setting(Some("baseline")).unwrap(), Isa::Baseline);
        for isa in Isa::ALL {
            let got = Isa::from_setting(Some(isa.name()));
            assert_eq!(got.is_ok(), isa.is_available(), "{isa}");
        }
        let err = Isa::from_setting(Some("neon9")).unwrap_err().to_string();
        assert!(
            err.starts_with("UWBPHASE_ISA: expected auto or a path"),
            "{err}"
        );
        assert!(err.ends_with("got \"neon9\""), "{err}");
        assert!(Isa::Baseline.is_available());
        assert!(Isa::available().any(|isa| isa == Isa::best()));
    }

    struct Sum<'a>(&'a [f64]);

    impl Kernel for Sum<'_> {
        type Output = f64;
        #[inline(always)]
        fn run(self) -> f64 {
            self.0.iter().sum()
        }
    }

    #[test]
    fn every_path_runs_the_kernel() {
        let x: Vec<f64> = (0..100).map(|i| 0.1 * i as f64).collect();
        let expect: f64 = x.iter().sum();
        for isa in Isa::ALL {
            // unavailable paths fall back to the baseline
            assert_eq!(isa.run(Sum(&x)).to_bits(), expect.to_bits(), "{isa}");
        }
    }
}
