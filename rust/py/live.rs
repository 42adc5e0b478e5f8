//! The live reader (`crate::live`) as `uwbphase._core.LiveReader`: the reader thread reads a
//! byte stream's descriptor and decodes it without Python; `take` waits for captures and runs
//! them through their device's tracker with the GIL released, then builds, once per batch,
//! the estimates (a tuple each: `CAPTURE_FIELDS`, then stages, device id, arrival time).

use std::time::Duration;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyString, PyTuple};

use super::conversions::to_count;
use super::ranger::{PyRanger, PyValue};
use super::wire::event_dict;
use crate::live::{Link, QueuedCapture, Reader, Trackers};
use crate::pipeline::CaptureOutput;

/// A live stream's reader thread and its trackers (one per device id).
#[pyclass(name = "LiveReader", module = "uwbphase._core")]
struct PyLiveReader {
    reader: Reader,
    trackers: Trackers,
    stages: Py<PyString>,
    keep_cir: bool,
    rejected: u64,
}

/// What `take` returns.
type Taken<'py> = (
    Bound<'py, PyList>,
    Option<Bound<'py, PyList>>,
    Bound<'py, PyList>,
    Bound<'py, PyBytes>,
    &'static str,
);

/// A capture's fields in `uwbphase.sources.Capture`'s order (the CIR a complex64 array).
fn capture_tuple<'py>(py: Python<'py>, c: &QueuedCapture) -> PyResult<Bound<'py, PyTuple>> {
    let fields = (
        c.device_id,
        c.channel,
        c.t_s,
        c.fp_index,
        PyArray1::from_slice(py, &c.cir),
        c.arrival_s,
        c.seq,
        c.rx_timestamp,
        c.flags,
        c.sample_format,
        c.window_start,
        c.preamble_symbols,
    );
    fields.into_pyobject(py)
}

impl PyLiveReader {
    /// One estimate: the record's values, the stages, the device id and the arrival time.
    fn estimate_tuple<'py>(
        &self,
        py: Python<'py>,
        c: &QueuedCapture,
        o: &CaptureOutput,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let mut items: Vec<Bound<'py, PyAny>> = Vec::with_capacity(24);
        for v in o.values() {
            items.push(PyValue(v).into_pyobject(py)?);
        }
        items.push(self.stages.bind(py).clone().into_any());
        items.push(c.device_id.into_pyobject(py)?.into_any());
        items.push(c.arrival_s.into_pyobject(py)?.into_any());
        PyTuple::new(py, items)
    }
}

#[pymethods]
impl PyLiveReader {
    /// `ranger`: the tracker each device's is a copy of (fresh, never run); `stages` its
    /// stages (the estimates' `stages` field); at most `queue_size` captures wait;
    /// `keep_bytes`: `take` returns the stream's bytes (a capture log); `keep_cir`: and the
    /// captures themselves.
    #[new]
    #[pyo3(signature = (ranger, stages, *, queue_size, keep_bytes, keep_cir))]
    fn new(
        ranger: PyRef<'_, PyRanger>,
        stages: Bound<'_, PyString>,
        queue_size: i64,
        keep_bytes: bool,
        keep_cir: bool,
    ) -> PyResult<Self> {
        Ok(PyLiveReader {
            reader: Reader::new(to_count("queue_size", queue_size)?, keep_bytes),
            trackers: Trackers::new(ranger.core().clone()),
            stages: stages.unbind(),
            keep_cir,
            rejected: 0,
        })
    }

    /// Starts reading (a duplicate of) the descriptor `fd`; the decoder goes on from the last.
    fn attach(&mut self, fd: i32) -> PyResult<()> {
        Ok(self.reader.attach(fd)?)
    }

    /// Waits up to `timeout_s` for captures (not while the link is down), tracks them with
    /// the GIL released; returns (estimates, captures or None, events, bytes, link: "open",
    /// "lost" or "stopped"). A capture its tracker refuses is counted (`rejected`).
    fn take<'py>(&mut self, py: Python<'py>, timeout_s: f64) -> PyResult<Taken<'py>> {
        let timeout =
            Duration::try_from_secs_f64(timeout_s.max(0.0)).unwrap_or(Duration::from_secs(3600));
        let (reader, trackers) = (&self.reader, &mut self.trackers);
        let (batch, outputs) = py.detach(|| {
            let batch = reader.take(timeout);
            let outputs: Vec<Option<CaptureOutput>> = batch
                .captures
                .iter()
                .map(|c| trackers.process(c).ok())
                .collect();
            (batch, outputs)
        });
        let estimates = PyList::empty(py);
        let captures = self.keep_cir.then(|| PyList::empty(py));
        for (c, o) in batch.captures.iter().zip(&outputs) {
            let Some(o) = o else {
                self.rejected += 1;
                continue;
            };
            estimates.append(self.estimate_tuple(py, c, o)?)?;
            if let Some(list) = &captures {
                list.append(capture_tuple(py, c)?)?;
            }
        }
        let events = PyList::empty(py);
        for e in &batch.events {
            events.append(event_dict(py, e)?)?;
        }
        let link = match batch.link {
            Link::Open => "open",
            Link::Lost => "lost",
            Link::Stopped => "stopped",
        };
        Ok((
            estimates,
            captures,
            events,
            PyBytes::new(py, &batch.bytes),
            link,
        ))
    }

    /// Stops the reader thread (within 50 ms); what it queued is still taken.
    fn stop(&mut self, py: Python<'_>) {
        let reader = &mut self.reader;
        py.detach(|| reader.stop());
    }

    /// The decoder's counters (every fault kind, what was delivered), by name.
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, value) in self.reader.counters().named() {
            d.set_item(name, value)?;
        }
        Ok(d)
    }

    /// Captures dropped because the queue was full.
    #[getter]
    fn dropped(&self) -> u64 {
        self.reader.dropped()
    }

    /// Captures queued now.
    #[getter]
    fn queue_len(&self) -> usize {
        self.reader.queue_len()
    }

    /// Captures their tracker refused (a channel it has not, non-finite samples).
    #[getter]
    fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Whether `take` returns the captures too (for the sinks of (capture, estimate) pairs).
    #[getter]
    fn keep_cir(&self) -> bool {
        self.keep_cir
    }

    #[setter]
    fn set_keep_cir(&mut self, keep: bool) {
        self.keep_cir = keep;
    }

    /// Device ids that have a tracker.
    #[getter]
    fn devices(&self) -> Vec<u8> {
        self.trackers.devices()
    }
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLiveReader>()
}
