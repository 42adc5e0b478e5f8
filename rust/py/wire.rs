//! The pyo3 seam of the wire format (`crate::wire`): the streaming decoder as a class, the
//! frame builders and COBS as functions. Decoding releases the GIL.

use numpy::{Complex32, IntoPyArray, PyArray1, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

use crate::wire::frame::{self, CaptureHeader};
use crate::wire::{cobs, Decoded, Decoder, Event, SampleFormat};
use crate::CoreError;

/// A core error as the package's InputError (mapped once: rust/py/errors.rs).
fn value_error(e: CoreError) -> PyErr {
    PyErr::from(e)
}

fn int_in<T: TryFrom<i64>>(name: &'static str, value: i64, range: &str) -> PyResult<T> {
    T::try_from(value).map_err(|_| {
        value_error(CoreError::invalid(
            name,
            format!("an integer in {range}"),
            value,
        ))
    })
}

/// Streaming decoder of wire format v1 (`uwbphase._core.WireDecoder`).
#[pyclass(name = "WireDecoder", module = "uwbphase._core")]
pub struct PyWireDecoder {
    inner: Decoder,
    out: Decoded,
}

pub(super) fn event_dict<'py>(py: Python<'py>, e: &Event) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match e {
        Event::Hello {
            seq,
            device_id,
            chip_id,
            firmware,
        } => {
            d.set_item("kind", "hello")?;
            d.set_item("seq", seq)?;
            d.set_item("device_id", device_id)?;
            d.set_item("chip_id", chip_id)?;
            d.set_item("firmware", firmware)?;
        }
        Event::Status {
            seq,
            device_id,
            captures_read,
            captures_dropped,
            rx_errors,
        } => {
            d.set_item("kind", "status")?;
            d.set_item("seq", seq)?;
            d.set_item("device_id", device_id)?;
            d.set_item("captures_read", captures_read)?;
            d.set_item("captures_dropped", captures_dropped)?;
            d.set_item("rx_errors", rx_errors)?;
        }
        Event::LogHeader { json } => {
            d.set_item("kind", "log_header")?;
            d.set_item("json", json)?;
        }
        Event::Version { version } => {
            d.set_item("kind", "version")?;
            d.set_item("version", version)?;
        }
    }
    Ok(d)
}

/// The decoded columns as numpy arrays, and the events, then the buffers cleared for reuse.
fn take_output<'py>(
    py: Python<'py>,
    out: &mut Decoded,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyList>)> {
    let d = PyDict::new(py);
    d.set_item("seq", out.seq.clone().into_pyarray(py))?;
    d.set_item("device_id", out.device_id.clone().into_pyarray(py))?;
    d.set_item("channel", out.channel.clone().into_pyarray(py))?;
    d.set_item("flags", out.flags.clone().into_pyarray(py))?;
    d.set_item("sample_format", out.format.clone().into_pyarray(py))?;
    d.set_item("rx_timestamp", out.rx_timestamp.clone().into_pyarray(py))?;
    d.set_item("t_s", out.t_s.clone().into_pyarray(py))?;
    d.set_item("fp_index", out.fp_index.clone().into_pyarray(py))?;
    d.set_item(
        "first_path_index",
        out.first_path_index.clone().into_pyarray(py),
    )?;
    d.set_item("window_start", out.window_start.clone().into_pyarray(py))?;
    d.set_item("n_samples", out.n_samples.clone().into_pyarray(py))?;
    d.set_item(
        "preamble_symbols",
        out.preamble_symbols.clone().into_pyarray(py),
    )?;
    d.set_item("arrival_s", out.arrival_s.clone().into_pyarray(py))?;
    let offsets: Vec<i64> = out.offsets.iter().map(|&o| o as i64).collect();
    d.set_item("offsets", offsets.into_pyarray(py))?;
    d.set_item("samples", out.samples.clone().into_pyarray(py))?;
    let events = take_events(py, out)?;
    Ok((d, events))
}

/// The events as dicts, then the buffers cleared for reuse.
fn take_events<'py>(py: Python<'py>, out: &mut Decoded) -> PyResult<Bound<'py, PyList>> {
    let events = PyList::empty(py);
    for e in &out.events {
        events.append(event_dict(py, e)?)?;
    }
    out.clear();
    Ok(events)
}

/// The decoded captures as one tuple each, in the field order of `uwbphase.sources.Capture`
/// (device_id, channel, t_s, fp_index, cir, arrival_s, seq, rx_timestamp, flags,
/// sample_format, window_start, preamble_symbols; cir a complex64 array of its own), and the
/// events; then the buffers cleared. A live link's read holds one frame or none: this builds
/// one array per capture instead of fifteen columns per read.
fn take_captures<'py>(
    py: Python<'py>,
    out: &mut Decoded,
) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyList>)> {
    let captures = PyList::empty(py);
    for k in 0..out.len() {
        let fields = (
            out.device_id[k],
            out.channel[k],
            out.t_s[k],
            out.fp_index[k],
            PyArray1::from_slice(py, out.cir(k)),
            out.arrival_s[k],
            out.seq[k],
            out.rx_timestamp[k],
            out.flags[k],
            out.format[k],
            out.window_start[k],
            out.preamble_symbols[k],
        );
        captures.append(fields)?;
    }
    let events = take_events(py, out)?;
    Ok((captures, events))
}

#[pymethods]
impl PyWireDecoder {
    #[new]
    fn new() -> Self {
        PyWireDecoder {
            inner: Decoder::new(),
            out: Decoded::default(),
        }
    }

    /// Feeds stream bytes that arrived at host time `arrival_s`; returns (columns, events).
    #[pyo3(signature = (data, arrival_s=f64::NAN))]
    fn feed<'py>(
        &mut self,
        py: Python<'py>,
        data: &[u8],
        arrival_s: f64,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyList>)> {
        let (dec, out) = (&mut self.inner, &mut self.out);
        py.detach(|| dec.feed(data, arrival_s, out));
        take_output(py, out)
    }

    /// Feeds stream bytes like `feed`; returns (captures, events), a tuple per capture in
    /// `uwbphase.sources.Capture`'s field order (what a live source hands on).
    #[pyo3(signature = (data, arrival_s=f64::NAN))]
    fn feed_captures<'py>(
        &mut self,
        py: Python<'py>,
        data: &[u8],
        arrival_s: f64,
    ) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyList>)> {
        let (dec, out) = (&mut self.inner, &mut self.out);
        py.detach(|| dec.feed(data, arrival_s, out));
        take_captures(py, out)
    }

    /// Feeds one datagram (one unencoded frame); returns (columns, events).
    #[pyo3(signature = (data, arrival_s=f64::NAN))]
    fn feed_datagram<'py>(
        &mut self,
        py: Python<'py>,
        data: &[u8],
        arrival_s: f64,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyList>)> {
        self.inner.feed_datagram(data, arrival_s, &mut self.out);
        take_output(py, &mut self.out)
    }

    /// The stream ended: decodes or counts its unterminated tail; returns (columns, events).
    fn finish<'py>(
        &mut self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyList>)> {
        self.inner.finish(&mut self.out);
        take_output(py, &mut self.out)
    }

    /// Counts of every fault kind and of what was delivered, by name.
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, value) in self.inner.counters().named() {
            d.set_item(name, value)?;
        }
        Ok(d)
    }

    /// Bytes of an unfinished frame waiting for their delimiter.
    #[getter]
    fn pending_bytes(&self) -> usize {
        self.inner.pending_bytes()
    }

    /// Decodes `data` `repeat` times with a fresh decoder each time (the GIL released) and
    /// returns the frames decoded per pass: a timing hook for `uwbphase bench`.
    fn decode_passes(&mut self, py: Python<'_>, data: &[u8], repeat: usize) -> usize {
        let out = &mut self.out;
        py.detach(|| {
            let mut n = 0;
            for _ in 0..repeat {
                let mut dec = Decoder::new();
                out.clear();
                dec.feed(data, f64::NAN, out);
                n = out.len();
            }
            out.clear();
            n
        })
    }
}

/// One capture frame (unencoded). Integer formats take samples whose parts are integers in
/// range.
#[pyfunction]
#[pyo3(signature = (seq, samples, *, device_id, channel, sample_format, flags, rx_timestamp,
    first_path_index, window_start, preamble_symbols))]
#[allow(clippy::too_many_arguments)]
fn wire_encode_capture<'py>(
    py: Python<'py>,
    seq: i64,
    samples: PyReadonlyArray1<'py, Complex32>,
    device_id: i64,
    channel: i64,
    sample_format: i64,
    flags: i64,
    rx_timestamp: i64,
    first_path_index: i64,
    window_start: i64,
    preamble_symbols: i64,
) -> PyResult<Bound<'py, PyBytes>> {
    let format = u8::try_from(sample_format)
        .ok()
        .and_then(SampleFormat::from_byte)
        .ok_or_else(|| {
            value_error(CoreError::invalid(
                "sample_format",
                "1 (int16), 2 (int24) or 3 (float32)",
                sample_format,
            ))
        })?;
    let n = samples.len();
    let header = CaptureHeader {
        device_id: int_in("device_id", device_id, "[0, 255]")?,
        channel: int_in("channel", channel, "[0, 255]")?,
        format,
        flags: int_in("flags", flags, "[0, 255]")?,
        rx_timestamp: int_in("rx_timestamp", rx_timestamp, "[0, 2**40)")?,
        first_path_index: int_in("first_path_index", first_path_index, "[0, 65535]")?,
        window_start: int_in("window_start", window_start, "[0, 65535]")?,
        n_samples: int_in("samples", n as i64, "length [0, 65535]")?,
        preamble_symbols: int_in("preamble_symbols", preamble_symbols, "[0, 65535]")?,
    };
    let values: Vec<Complex32> = match samples.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => samples.as_array().iter().copied().collect(),
    };
    let mut out = Vec::with_capacity(header.frame_len());
    frame::build_capture(
        &mut out,
        int_in("seq", seq, "[0, 2**32)")?,
        &header,
        &values,
    )
    .map_err(value_error)?;
    Ok(PyBytes::new(py, &out))
}

/// One hello frame (unencoded).
#[pyfunction]
fn wire_encode_hello<'py>(
    py: Python<'py>,
    seq: i64,
    device_id: i64,
    chip_id: i64,
    firmware: &str,
) -> PyResult<Bound<'py, PyBytes>> {
    let mut out = Vec::new();
    frame::build_hello(
        &mut out,
        int_in("seq", seq, "[0, 2**32)")?,
        int_in("device_id", device_id, "[0, 255]")?,
        int_in("chip_id", chip_id, "[0, 2**32)")?,
        firmware,
    )
    .map_err(value_error)?;
    Ok(PyBytes::new(py, &out))
}

/// One status frame (unencoded).
#[pyfunction]
fn wire_encode_status<'py>(
    py: Python<'py>,
    seq: i64,
    device_id: i64,
    captures_read: i64,
    captures_dropped: i64,
    rx_errors: i64,
) -> PyResult<Bound<'py, PyBytes>> {
    let mut out = Vec::new();
    let counts = [
        int_in("captures_read", captures_read, "[0, 2**32)")?,
        int_in("captures_dropped", captures_dropped, "[0, 2**32)")?,
        int_in("rx_errors", rx_errors, "[0, 2**32)")?,
    ];
    frame::build_status(
        &mut out,
        int_in("seq", seq, "[0, 2**32)")?,
        int_in("device_id", device_id, "[0, 255]")?,
        counts,
    );
    Ok(PyBytes::new(py, &out))
}

/// One log-header frame (kind 4, unencoded) holding `json` (at most 255 UTF-8 bytes).
#[pyfunction]
fn wire_encode_log_header<'py>(
    py: Python<'py>,
    seq: i64,
    json: &str,
) -> PyResult<Bound<'py, PyBytes>> {
    let mut out = Vec::new();
    frame::build_log_header(&mut out, int_in("seq", seq, "[0, 2**32)")?, json)
        .map_err(value_error)?;
    Ok(PyBytes::new(py, &out))
}

/// COBS encoding of `frame` followed by the `0x00` delimiter.
#[pyfunction]
fn wire_cobs_encode<'py>(py: Python<'py>, frame: &[u8]) -> Bound<'py, PyBytes> {
    let mut out = Vec::with_capacity(cobs::max_encoded_len(frame.len()) + 1);
    cobs::encode_into(frame, &mut out);
    PyBytes::new(py, &out)
}

/// Registers the wire-format bindings on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyWireDecoder>()?;
    m.add_function(wrap_pyfunction!(wire_encode_capture, m)?)?;
    m.add_function(wrap_pyfunction!(wire_encode_hello, m)?)?;
    m.add_function(wrap_pyfunction!(wire_encode_status, m)?)?;
    m.add_function(wrap_pyfunction!(wire_encode_log_header, m)?)?;
    m.add_function(wrap_pyfunction!(wire_cobs_encode, m)?)?;
    m.add("WIRE_MAX_FRAME_LEN", frame::MAX_FRAME_LEN)?;
    Ok(())
}
