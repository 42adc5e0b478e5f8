//! The streaming ranger (stages A-D) as a Python class, and its capture record.

use numpy::{Element, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use pyo3::IntoPyObjectExt;

use super::conversions::{bad_cir, data, position, to_channel, to_u64_seed, Cir};
use super::ranger_params;
use crate::pipeline::{BatchOutput, CaptureOutput, Column, Ranger, Stages, Value, CAPTURE_FIELDS};
use crate::CirSample;

/// Streaming ranger: stages A-D over captures of several channels.
#[pyclass(name = "Ranger", module = "uwbphase._core")]
pub(super) struct PyRanger {
    inner: Ranger,
}

impl PyRanger {
    /// The core ranger (the live reader copies it for each device: rust/py/live.rs).
    pub(super) fn core(&self) -> &Ranger {
        &self.inner
    }
}

/// One capture's values as a tuple in `CAPTURE_FIELDS` order (a tuple, not a dict: the
/// streaming call is made 125 times a second, and a tuple costs no key strings or hashing).
fn capture_tuple<'py>(py: Python<'py>, o: &CaptureOutput) -> PyResult<Bound<'py, PyTuple>> {
    // (straight from the record's fixed-size iterator: no intermediate Vec per capture)
    PyTuple::new(py, o.values().map(PyValue))
}

/// A record value as a Python object (float, int or bool).
pub(super) struct PyValue(pub(super) Value);

impl<'py> IntoPyObject<'py> for PyValue {
    type Target = PyAny;
    type Output = Bound<'py, PyAny>;
    type Error = PyErr;

    fn into_pyobject(self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match self.0 {
            Value::F64(x) => x.into_bound_py_any(py),
            Value::U8(x) => x.into_bound_py_any(py),
            Value::Bool(x) => x.into_bound_py_any(py),
        }
    }
}

/// A batch's columns as a dict of arrays keyed by `CAPTURE_FIELDS`.
fn batch_dict(py: Python<'_>, o: BatchOutput) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (name, column) in CAPTURE_FIELDS.iter().zip(o.columns()) {
        match column {
            Column::F64(x) => d.set_item(name, PyArray1::from_slice(py, x))?,
            Column::U8(x) => d.set_item(name, PyArray1::from_slice(py, x))?,
            Column::Bool(x) => d.set_item(name, PyArray1::from_slice(py, x))?,
        }
    }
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
        cir_sample_period_s, stages, params, *, seed))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        channels: Vec<i64>,
        center_frequencies_hz: Vec<f64>,
        tx_position_m: Vec<f64>,
        rx_position_m: Vec<f64>,
        cir_sample_period_s: f64,
        stages: &str,
        params: &Bound<'_, PyDict>,
        seed: i128,
    ) -> PyResult<Self> {
        let channels = channels
            .into_iter()
            .map(to_channel)
            .collect::<PyResult<Vec<u8>>>()?;
        let params = ranger_params::from_dict(params, channels.len())?;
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
    m.add(
        "RANGER_PARAMS",
        PyTuple::new(m.py(), ranger_params::RANGER_PARAMS)?,
    )?;
    m.add_class::<PyRanger>()
}
