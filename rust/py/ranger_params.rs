//! The `Ranger`'s parameters cross the seam as one dict whose keys are listed once, here: the
//! table below generates both [`RANGER_PARAMS`] (exported as `_core.RANGER_PARAMS`, and
//! checked against `config.py` and the stub by a test) and the conversion into
//! [`RangerParams`]. Every key must be present and no other is accepted.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use super::errors::InputError;
use crate::pipeline::RangerParams;

fn bad(name: &str, expected: &str, got: &Bound<'_, PyAny>) -> PyErr {
    InputError::new_err(format!("{name}: expected {expected}, got {got}"))
}

fn float(name: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    if v.is_instance_of::<PyBool>() {
        return Err(bad(name, "a number", v));
    }
    v.extract::<f64>().map_err(|_| bad(name, "a number", v))
}

fn integer(name: &str, v: &Bound<'_, PyAny>) -> PyResult<usize> {
    if v.is_instance_of::<PyBool>() {
        return Err(bad(name, "an integer >= 0", v));
    }
    v.extract::<usize>()
        .map_err(|_| bad(name, "an integer >= 0", v))
}

fn count(name: &str, v: &Bound<'_, PyAny>) -> PyResult<usize> {
    match integer(name, v) {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(bad(name, "an integer >= 1", v)),
    }
}

fn flag(name: &str, v: &Bound<'_, PyAny>) -> PyResult<bool> {
    if !v.is_instance_of::<PyBool>() {
        return Err(bad(name, "true or false", v));
    }
    v.extract::<bool>()
}

fn vector3(name: &str, v: &Bound<'_, PyAny>) -> PyResult<[f64; 3]> {
    v.extract::<[f64; 3]>()
        .map_err(|_| bad(name, "three numbers [x, y, z]", v))
}

fn floats(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    v.extract::<Vec<f64>>()
        .map_err(|_| bad(name, "a list of numbers (one per channel)", v))
}

macro_rules! ranger_params {
    ($($key:literal => $($field:ident).+ : $conv:ident),* $(,)?) => {
        /// Every key of the `params` dict of `_core.Ranger`.
        pub const RANGER_PARAMS: &[&str] = &[$($key),*];

        /// Sets the field named `key`; false for an unknown key.
        fn set(p: &mut RangerParams, key: &str, v: &Bound<'_, PyAny>) -> PyResult<bool> {
            match key {
                $($key => p.$($field).+ = $conv($key, v)?,)*
                _ => return Ok(false),
            }
            Ok(true)
        }
    };
}

ranger_params! {
    "upsample_factor" => upsample_factor: count,
    "cfar_guard_bins" => cfar.guard_bins: integer,
    "cfar_reference_bins" => cfar.reference_bins: integer,
    "cfar_threshold" => cfar.threshold: float,
    "cfar_smoothing" => cfar.smoothing: count,
    "cfar_side_ratio" => cfar_side_ratio: float,
    "cfar_resolve_merged" => resolve_merged_echoes: flag,
    "cfar_subtract_own_echoes" => subtract_own_echoes: flag,
    "los_before_bins" => los.before_bins: float,
    "los_after_bins" => los.after_bins: float,
    "los_relative_threshold" => los.relative_threshold: float,
    "los_first_peak_fraction" => los.first_peak_fraction: float,
    "los_exclusion_bins" => los_exclusion_bins: float,
    "max_distance_m" => max_distance_m: float,
    "confidence_slope_per_db" => confidence_slope_per_db: floats,
    "confidence_midpoint_db" => confidence_midpoint_db: floats,
    "range_offset_m" => range_offset_m: floats,
    "confidence_threshold" => confidence_threshold: float,
    "n_particles" => n_particles: count,
    "range_std_m" => filter.range_std_m: float,
    "phase_std_rad" => filter.phase_std_rad: float,
    "process_std_m" => filter.process_std_m: float,
    "process_std_mps" => filter.process_std_mps: float,
    "init_std_m" => filter.init_std_m: float,
    "init_std_mps" => filter.init_std_mps: float,
    "ess_threshold" => filter.ess_threshold: float,
    "process_noise_ref_dt_s" => filter.process_noise_ref_dt_s: float,
    "range_dof" => filter.range_dof: float,
    "offset_std_m" => filter.offset_std_m: float,
    "range_candidates" => range_candidates: count,
    "range_outlier_weight" => range_outlier_weight: float,
    "range_bias_std_m" => range_bias_std_m: float,
    "init_window_s" => init_window_s: float,
    "phase_association_gate_m" => phase_association_gate_m: float,
    "phase_continuity_bins" => phase_continuity_bins: float,
    "phase_soft_gating" => phase_soft_gating: flag,
    "phase_outlier_weight" => phase_outlier_weight: float,
    "max_speed_mps" => max_speed_mps: float,
    "track_recovery" => track_recovery: flag,
    "lost_after_s" => lost_after_s: float,
    "max_gap_s" => max_gap_s: float,
    "acquisition_min_support" => acquisition_min_support: float,
    "target_normal" => target_normal: vector3,
}

/// The parameters from a dict holding exactly the keys of [`RANGER_PARAMS`] (the core then
/// validates their domains).
pub fn from_dict(d: &Bound<'_, PyDict>, n_channels: usize) -> PyResult<RangerParams> {
    let mut p = RangerParams::paper_defaults(n_channels);
    for (k, v) in d.iter() {
        let key: String = k
            .extract()
            .map_err(|_| InputError::new_err(format!("params: expected string keys, got {k}")))?;
        if !set(&mut p, &key, &v)? {
            return Err(InputError::new_err(format!(
                "params: unknown key {key:?} (known: {})",
                RANGER_PARAMS.join(", ")
            )));
        }
    }
    let missing: Vec<&str> = RANGER_PARAMS
        .iter()
        .copied()
        .filter(|k| !d.contains(*k).unwrap_or(false))
        .collect();
    if !missing.is_empty() {
        return Err(InputError::new_err(format!(
            "params: missing {}",
            missing.join(", ")
        )));
    }
    Ok(p)
}
