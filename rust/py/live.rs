//! The live reader (`crate::live`) as `uwbphase._core.LiveReader`: the reader thread reads a
//! byte stream's descriptor and decodes it without Python; `take` waits for captures, runs
//! them through their device's tracker and writes the compiled sinks with the GIL released,
//! then builds, once per batch, the estimates (a tuple each: `CAPTURE_FIELDS`, then stages,
//! device id, arrival time).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyString, PyTuple};

use super::conversions::to_count;
use super::ranger::{PyRanger, PyValue};
use super::wire::event_dict;
use crate::live::Reader;
use crate::live::{Consumer, Format, Layout, Link, LogRecorder, NativeSink, QueuedCapture};
use crate::live::{Trackers, Transport};
use crate::pipeline::CaptureOutput;
use crate::CoreError;

/// A live stream's reader thread, its trackers (one per device id) and compiled sinks.
/// Every method takes `&self` (the consumer behind a lock): one thread may stop the reader,
/// or read its counters, while another waits in `take`.
#[pyclass(name = "LiveReader", module = "uwbphase._core")]
struct PyLiveReader {
    reader: Reader,
    consumer: Mutex<Consumer>,
    stages: Py<PyString>,
    keep_cir: AtomicBool,
    rejected: AtomicU64,
}

/// What `take` returns.
type Taken<'py> = (
    Bound<'py, PyList>,
    Option<Bound<'py, PyList>>,
    Bound<'py, PyList>,
    Bound<'py, PyBytes>,
    &'static str,
    Option<Vec<f64>>,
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

/// A duration in seconds from Python: negative or NaN is zero, beyond range an hour.
fn seconds(s: f64) -> Duration {
    Duration::try_from_secs_f64(s.max(0.0)).unwrap_or(Duration::from_secs(3600))
}

impl PyLiveReader {
    fn consumer(&self) -> MutexGuard<'_, Consumer> {
        self.consumer.lock().unwrap_or_else(|e| e.into_inner())
    }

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
            consumer: Mutex::new(Consumer::new(Trackers::new(ranger.core().clone()))),
            stages: stages.unbind(),
            keep_cir: AtomicBool::new(keep_cir),
            rejected: AtomicU64::new(0),
        })
    }

    /// Starts reading (a duplicate of) the descriptor `fd`; the decoder goes on from the last.
    fn attach(&self, fd: i32) -> PyResult<()> {
        Ok(self.reader.attach(fd)?)
    }

    /// A compiled sink on (a duplicate of) `fd`: `kind` "csv" (a row per estimate, `write`;
    /// no more output after a failure) or "udp" (a JSON object per datagram, `send` on a
    /// connected socket; a failure does not stop it); `columns` in output order. Returns
    /// its index (in `sink_errors`).
    fn add_sink(
        &self,
        py: Python<'_>,
        kind: &str,
        fd: i32,
        columns: Vec<String>,
    ) -> PyResult<usize> {
        let (format, transport, stop_on_error) = match kind {
            "csv" => (Format::CsvRow, Transport::Write, true),
            "udp" => (Format::Json, Transport::Datagram, false),
            _ => return Err(CoreError::invalid("kind", "\"csv\" or \"udp\"", kind).into()),
        };
        let layout = Layout::new(format, &columns)?;
        let sink = NativeSink::new(fd, layout, transport, stop_on_error)?;
        // (the consumer's lock waited for without the GIL: a take may hold it)
        Ok(py.detach(|| {
            let mut consumer = self.consumer();
            consumer.sinks.push(sink);
            consumer.sinks.len() - 1
        }))
    }

    /// From now on the reader thread appends every byte it reads to the capture log on
    /// (a duplicate of) `fd`, before decoding; `header_prefix`: the log header's JSON without
    /// `,"host_time_unix_s":...}`; `at_boundary`: the file ends with a whole frame.
    fn record_to(&self, fd: i32, header_prefix: &str, at_boundary: bool) -> PyResult<()> {
        let recorder = LogRecorder::new(fd, header_prefix, at_boundary)?;
        self.reader.record_to(recorder);
        Ok(())
    }

    /// Marks the host time in the capture log (after a reconnect).
    fn mark_log(&self) {
        self.reader.mark_log();
    }

    /// The errno of the write that stopped the capture log, or None.
    #[getter]
    fn record_error(&self) -> Option<i32> {
        self.reader.record_error()
    }

    /// Closes the capture log's descriptor of the reader (the caller closes its own).
    fn stop_recording(&self) {
        self.reader.stop_recording();
    }

    /// The compiled sinks' failures since the last call: (index, errno) each.
    fn sink_errors(&self, py: Python<'_>) -> Vec<(usize, i32)> {
        py.detach(|| {
            let mut out = Vec::new();
            for (k, sink) in self.consumer().sinks.iter_mut().enumerate() {
                out.extend(sink.errors.drain(..).map(|e| (k, e)));
            }
            out
        })
    }

    /// Closes the compiled sinks' descriptors (the caller closes its own).
    fn close_sinks(&self, py: Python<'_>) {
        py.detach(|| self.consumer().sinks.clear());
    }

    /// Waits up to `timeout_s` for captures (not while the link is down), tracks them and
    /// writes the compiled sinks with the GIL released, going on for `gather_s` after the
    /// first; returns (estimates, captures or None, events, bytes, link: "open", "lost" or
    /// "stopped", the time each estimate left the compiled sinks or None without any). A
    /// capture its tracker refuses is counted (`rejected`).
    #[pyo3(signature = (timeout_s, gather_s=0.0))]
    fn take<'py>(&self, py: Python<'py>, timeout_s: f64, gather_s: f64) -> PyResult<Taken<'py>> {
        let (reader, consumer) = (&self.reader, &self.consumer);
        let (taken, compiled_sinks) = py.detach(|| {
            let mut consumer = consumer.lock().unwrap_or_else(|e| e.into_inner());
            let taken = consumer.take(reader, seconds(timeout_s), seconds(gather_s));
            (taken, !consumer.sinks.is_empty())
        });
        let estimates = PyList::empty(py);
        let captures = self
            .keep_cir
            .load(Ordering::Relaxed)
            .then(|| PyList::empty(py));
        let mut sent = Vec::with_capacity(taken.sent_s.len());
        for ((c, o), &s) in taken.captures.iter().zip(&taken.outputs).zip(&taken.sent_s) {
            let Some(o) = o else {
                self.rejected.fetch_add(1, Ordering::Relaxed);
                continue;
            };
            estimates.append(self.estimate_tuple(py, c, o)?)?;
            sent.push(s);
            if let Some(list) = &captures {
                list.append(capture_tuple(py, c)?)?;
            }
        }
        let events = PyList::empty(py);
        for e in &taken.events {
            events.append(event_dict(py, e)?)?;
        }
        let link = match taken.link {
            Link::Open => "open",
            Link::Lost => "lost",
            Link::Stopped => "stopped",
        };
        let sent = compiled_sinks.then_some(sent);
        let bytes = PyBytes::new(py, &taken.bytes);
        Ok((estimates, captures, events, bytes, link, sent))
    }

    /// Stops the reader thread (within 50 ms); what it queued is still taken.
    fn stop(&self, py: Python<'_>) {
        let reader = &self.reader;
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
        self.rejected.load(Ordering::Relaxed)
    }

    /// Whether `take` returns the captures too (for the sinks of (capture, estimate) pairs).
    #[getter]
    fn keep_cir(&self) -> bool {
        self.keep_cir.load(Ordering::Relaxed)
    }

    #[setter]
    fn set_keep_cir(&self, keep: bool) {
        self.keep_cir.store(keep, Ordering::Relaxed);
    }

    /// Device ids that have a tracker.
    #[getter]
    fn devices(&self, py: Python<'_>) -> Vec<u8> {
        py.detach(|| self.consumer().trackers.devices())
    }
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLiveReader>()
}
