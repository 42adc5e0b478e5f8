//! The streaming ranger (stages A-D) as a Python class, and its capture record.

use numpy::{Element, IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use pyo3::IntoPyObjectExt;

use super::conversions::{
    bad_cir, data, position, to_channel, to_count, to_u64_seed, to_usize, Cir,
};
use crate::cfar::CfarParams;
use crate::filter::FilterParams;
use crate::peak::LosParams;
use crate::pipeline::{BatchOutput, CaptureOutput, Ranger, RangerParams, Stages};
use crate::CirSample;

/// Streaming ranger: stages A-D over captures of several channels.
#[pyclass(name = "Ranger", module = "uwbphase._core")]
struct PyRanger {
    inner: Ranger,
}

/// Names of the values of one capture, in the order `Ranger.process` returns them (the keys of
/// `Ranger.process_batch`'s dict are the same).
pub(super) const CAPTURE_FIELDS: [&str; 16] = [
    "t_s",
    "channel",
    "los_position_bins",
    "target_position_bins",
    "detected",
    "snr_db",
    "coarse_distance_m",
    "phase_rad",
    "dphi_rad",
    "confidence",
    "phase_used",
    "distance_m",
    "velocity_mps",
    "std_m",
    "ess",
    "resampled",
];

/// One capture's values as a tuple in [`CAPTURE_FIELDS`] order (a tuple, not a dict: the
/// streaming call is made 125 times a second, and a tuple costs no key strings or hashing).
fn capture_tuple<'py>(py: Python<'py>, o: &CaptureOutput) -> PyResult<Bound<'py, PyTuple>> {
    let items = [
        o.t_s.into_bound_py_any(py)?,
        o.channel.into_bound_py_any(py)?,
        o.los_position_bins.into_bound_py_any(py)?,
        o.target_position_bins.into_bound_py_any(py)?,
        o.detected.into_bound_py_any(py)?,
        o.snr_db.into_bound_py_any(py)?,
        o.coarse_distance_m.into_bound_py_any(py)?,
        o.phase_rad.into_bound_py_any(py)?,
        o.dphi_rad.into_bound_py_any(py)?,
        o.confidence.into_bound_py_any(py)?,
        o.phase_used.into_bound_py_any(py)?,
        o.distance_m.into_bound_py_any(py)?,
        o.velocity_mps.into_bound_py_any(py)?,
        o.std_m.into_bound_py_any(py)?,
        o.ess.into_bound_py_any(py)?,
        o.resampled.into_bound_py_any(py)?,
    ];
    PyTuple::new(py, items)
}

fn batch_dict(py: Python<'_>, o: BatchOutput) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", o.t_s.into_pyarray(py))?;
    d.set_item("channel", o.channel.into_pyarray(py))?;
    d.set_item("los_position_bins", o.los_position_bins.into_pyarray(py))?;
    d.set_item(
        "target_position_bins",
        o.target_position_bins.into_pyarray(py),
    )?;
    d.set_item("detected", o.detected.into_pyarray(py))?;
    d.set_item("snr_db", o.snr_db.into_pyarray(py))?;
    d.set_item("coarse_distance_m", o.coarse_distance_m.into_pyarray(py))?;
    d.set_item("phase_rad", o.phase_rad.into_pyarray(py))?;
    d.set_item("dphi_rad", o.dphi_rad.into_pyarray(py))?;
    d.set_item("confidence", o.confidence.into_pyarray(py))?;
    d.set_item("phase_used", o.phase_used.into_pyarray(py))?;
    d.set_item("distance_m", o.distance_m.into_pyarray(py))?;
    d.set_item("velocity_mps", o.velocity_mps.into_pyarray(py))?;
    d.set_item("std_m", o.std_m.into_pyarray(py))?;
    d.set_item("ess", o.ess.into_pyarray(py))?;
    d.set_item("resampled", o.resampled.into_pyarray(py))?;
    Ok(d)
}

fn run_batch<T: CirSample + Element>(
    py: Python<'_>,
    ranger: &mut Ranger,
    cir: &PyReadonlyArray2<'_, T>,
    fp: &[f64],
    ch: &[u8],
    t: &[f64],
) -> PyResult<BatchOutput> {
    let m = cir.shape()[1];
    let rows = data(cir);
    Ok(py.detach(|| ranger.process_batch(&rows, m, fp, ch, t))?)
}

#[pymethods]
impl PyRanger {
    #[new]
    #[pyo3(signature = (channels, center_frequencies_hz, tx_position_m, rx_position_m,
        cir_sample_period_s, stages, *, upsample_factor, cfar_guard_bins, cfar_reference_bins,
        cfar_threshold, cfar_smoothing, los_before_bins, los_after_bins, los_relative_threshold,
        los_exclusion_bins, max_distance_m, confidence_slope_per_db, confidence_midpoint_db,
        confidence_threshold, n_particles, range_std_m, phase_std_rad, process_std_m,
        process_std_mps, init_std_m, init_std_mps, ess_threshold, process_noise_ref_dt_s,
        range_dof, range_candidates, offset_std_m, init_window_s, phase_association_gate_m,
        phase_continuity_bins, seed))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        channels: Vec<i64>,
        center_frequencies_hz: Vec<f64>,
        tx_position_m: Vec<f64>,
        rx_position_m: Vec<f64>,
        cir_sample_period_s: f64,
        stages: &str,
        upsample_factor: i64,
        cfar_guard_bins: i64,
        cfar_reference_bins: i64,
        cfar_threshold: f64,
        cfar_smoothing: i64,
        los_before_bins: f64,
        los_after_bins: f64,
        los_relative_threshold: f64,
        los_exclusion_bins: f64,
        max_distance_m: f64,
        confidence_slope_per_db: Vec<f64>,
        confidence_midpoint_db: Vec<f64>,
        confidence_threshold: f64,
        n_particles: i64,
        range_std_m: f64,
        phase_std_rad: f64,
        process_std_m: f64,
        process_std_mps: f64,
        init_std_m: f64,
        init_std_mps: f64,
        ess_threshold: f64,
        process_noise_ref_dt_s: f64,
        range_dof: f64,
        range_candidates: i64,
        offset_std_m: f64,
        init_window_s: f64,
        phase_association_gate_m: f64,
        phase_continuity_bins: f64,
        seed: i128,
    ) -> PyResult<Self> {
        let channels = channels
            .into_iter()
            .map(to_channel)
            .collect::<PyResult<Vec<u8>>>()?;
        let params = RangerParams {
            upsample_factor: to_count("upsample_factor", upsample_factor)?,
            cfar: CfarParams {
                guard_bins: to_usize("cfar_guard_bins", cfar_guard_bins)?,
                reference_bins: to_usize("cfar_reference_bins", cfar_reference_bins)?,
                threshold: cfar_threshold,
                smoothing: to_count("cfar_smoothing", cfar_smoothing)?,
            },
            los: LosParams {
                before_bins: los_before_bins,
                after_bins: los_after_bins,
                relative_threshold: los_relative_threshold,
            },
            los_exclusion_bins,
            max_distance_m,
            confidence_slope_per_db,
            confidence_midpoint_db,
            confidence_threshold,
            n_particles: to_count("n_particles", n_particles)?,
            filter: FilterParams {
                range_std_m,
                phase_std_rad,
                process_std_m,
                process_std_mps,
                init_std_m,
                init_std_mps,
                ess_threshold,
                process_noise_ref_dt_s,
                range_dof,
                offset_std_m,
            },
            range_candidates: to_count("range_candidates", range_candidates)?,
            init_window_s,
            phase_association_gate_m,
            phase_continuity_bins,
        };
        let inner = Ranger::new(
            &channels,
            &center_frequencies_hz,
            position("tx_position_m", &tx_position_m)?,
            position("rx_position_m", &rx_position_m)?,
            cir_sample_period_s,
            Stages::parse(stages)?,
            params,
            to_u64_seed(seed)?,
        )?;
        Ok(Self { inner })
    }

    /// Processes one capture (complex64 or complex128 CIR); returns its values as a tuple in
    /// `CAPTURE_FIELDS` order.
    fn process<'py>(
        &mut self,
        py: Python<'py>,
        cir: &Bound<'py, PyAny>,
        fp_index: f64,
        channel: i64,
        t_s: f64,
    ) -> PyResult<Bound<'py, PyTuple>> {
        const EXPECTED: &str = "a 1-D complex64 or complex128 array";
        let channel = to_channel(channel)?;
        let ranger = &mut self.inner;
        let out = match Cir::<numpy::Ix1>::extract(cir) {
            Some(Cir::C128(a)) => {
                let s = data(&a);
                py.detach(|| ranger.process(&s, fp_index, channel, t_s))
            }
            Some(Cir::C64(a)) => {
                let s = data(&a);
                py.detach(|| ranger.process(&s, fp_index, channel, t_s))
            }
            None => return Err(bad_cir(cir, "cir", EXPECTED)),
        }?;
        capture_tuple(py, &out)
    }

    /// Processes `n` captures in Rust with the GIL released; returns a dict of arrays.
    fn process_batch<'py>(
        &mut self,
        py: Python<'py>,
        cir: &Bound<'py, PyAny>,
        fp_index: PyReadonlyArray1<'py, f64>,
        channel: PyReadonlyArray1<'py, u8>,
        t_s: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        const EXPECTED: &str = "a 2-D complex64 or complex128 array [n, m]";
        let (fp, ch, t) = (data(&fp_index), data(&channel), data(&t_s));
        let ranger = &mut self.inner;
        let out = match Cir::<numpy::Ix2>::extract(cir) {
            Some(Cir::C64(a)) => run_batch(py, ranger, &a, &fp, &ch, &t)?,
            Some(Cir::C128(a)) => run_batch(py, ranger, &a, &fp, &ch, &t)?,
            None => return Err(bad_cir(cir, "cir", EXPECTED)),
        };
        batch_dict(py, out)
    }
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("CAPTURE_FIELDS", PyTuple::new(m.py(), CAPTURE_FIELDS)?)?;
    m.add_class::<PyRanger>()
}
