//! Which stages run: `A` (coarse distance only), `AD` (+ filter, range only), `ABD`
//! (+ phase always), `ABCD` (+ confidence gating of the phase).

use crate::{CoreError, CoreResult};

/// The stage set of a [`Ranger`](super::Ranger).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stages {
    A,
    AD,
    ABD,
    ABCD,
}

impl Stages {
    /// Parses `"A"`, `"AD"`, `"ABD"` or `"ABCD"`.
    pub fn parse(s: &str) -> CoreResult<Self> {
        match s {
            "A" => Ok(Stages::A),
            "AD" => Ok(Stages::AD),
            "ABD" => Ok(Stages::ABD),
            "ABCD" => Ok(Stages::ABCD),
            other => Err(CoreError::invalid(
                "stages",
                "one of \"A\", \"AD\", \"ABD\", \"ABCD\"",
                format!("{other:?}"),
            )),
        }
    }

    /// The stage string.
    pub fn as_str(&self) -> &'static str {
        match self {
            Stages::A => "A",
            Stages::AD => "AD",
            Stages::ABD => "ABD",
            Stages::ABCD => "ABCD",
        }
    }

    /// Stage D (particle filter) runs.
    pub fn uses_filter(&self) -> bool {
        !matches!(self, Stages::A)
    }

    /// Stage B (phase) feeds the filter.
    pub fn uses_phase(&self) -> bool {
        matches!(self, Stages::ABD | Stages::ABCD)
    }

    /// Stage C (confidence gating) is applied.
    pub fn uses_gating(&self) -> bool {
        matches!(self, Stages::ABCD)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_parse() {
        for s in ["A", "AD", "ABD", "ABCD"] {
            assert_eq!(Stages::parse(s).unwrap().as_str(), s);
        }
        assert!(Stages::parse("ABC").is_err());
        assert!(Stages::parse("").is_err());
    }
}
