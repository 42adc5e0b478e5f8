//! The compiled sinks: a track CSV row or a JSON datagram per estimate, written by the
//! consumer right after tracking (the GIL released), byte for byte what the Python sinks
//! (`python/uwbphase/live/sinks.py`) write.
//!
//! CSV: floats as Python's `repr` (`crate::float_text`), integers in decimal, booleans `1`/`0`.
//! JSON (one compact object, keys in the given order): floats as `repr`, a non-finite float
//! `null` (JSON has no NaN), booleans `true`/`false`. Each row is one `write` on the caller's
//! `O_APPEND` descriptor (a killed process leaves every complete row); each datagram one
//! `send` on a connected UDP socket.

use std::os::fd::{AsRawFd, OwnedFd, RawFd};

use crate::float_text::push_repr;
use crate::pipeline::{CaptureOutput, Value, CAPTURE_FIELDS};
use crate::{CoreError, CoreResult};

use super::reader::duplicate;

/// Where a column's value comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cell {
    /// Index in [`CAPTURE_FIELDS`].
    Output(usize),
    DeviceId,
    ArrivalS,
}

/// The text of one estimate: a CSV row or a JSON object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    CsvRow,
    Json,
}

/// One estimate's values as a sink formats them: the capture record, then where it came from.
pub struct Row<'a> {
    pub output: &'a CaptureOutput,
    pub device_id: u8,
    pub arrival_s: f64,
}

/// A sink's columns (or keys) and how it writes them.
#[derive(Debug, Clone)]
pub struct Layout {
    format: Format,
    names: Vec<String>,
    cells: Vec<Cell>,
}

impl Layout {
    /// `names`: fields of [`CAPTURE_FIELDS`], `device_id` or `arrival_s`, in output order.
    pub fn new(format: Format, names: &[String]) -> CoreResult<Self> {
        let cells = names
            .iter()
            .map(|name| match name.as_str() {
                "device_id" => Ok(Cell::DeviceId),
                "arrival_s" => Ok(Cell::ArrivalS),
                n => CAPTURE_FIELDS
                    .iter()
                    .position(|&f| f == n)
                    .map(Cell::Output)
                    .ok_or_else(|| {
                        CoreError::invalid("columns", "capture fields, device_id, arrival_s", n)
                    }),
            })
            .collect::<CoreResult<Vec<Cell>>>()?;
        Ok(Layout {
            format,
            names: names.to_vec(),
            cells,
        })
    }

    /// Appends the row's text (a CSV row ends with `\n`; a JSON object has none).
    pub fn write(&self, out: &mut String, row: &Row<'_>) {
        let values: Vec<Value> = row.output.values().collect();
        if self.format == Format::Json {
            out.push('{');
        }
        for (k, (cell, name)) in self.cells.iter().zip(&self.names).enumerate() {
            if k > 0 {
                out.push(',');
            }
            if self.format == Format::Json {
                out.push('"');
                out.push_str(name);
                out.push_str("\":");
            }
            let value = match *cell {
                Cell::Output(i) => values.get(i).copied().unwrap_or(Value::F64(f64::NAN)),
                Cell::DeviceId => Value::U8(row.device_id),
                Cell::ArrivalS => Value::F64(row.arrival_s),
            };
            self.push_value(out, value);
        }
        match self.format {
            Format::Json => out.push('}'),
            Format::CsvRow => out.push('\n'),
        }
    }

    fn push_value(&self, out: &mut String, value: Value) {
        match (value, self.format) {
            (Value::F64(x), Format::Json) if !x.is_finite() => out.push_str("null"),
            (Value::F64(x), _) => push_repr(out, x),
            (Value::U8(x), _) => out.push_str(&x.to_string()),
            (Value::Bool(b), Format::CsvRow) => out.push(if b { '1' } else { '0' }),
            (Value::Bool(b), Format::Json) => out.push_str(if b { "true" } else { "false" }),
        }
    }
}

/// How a sink's bytes leave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// `write` until all is written (a regular file opened `O_APPEND`).
    Write,
    /// One `send` per estimate (a connected datagram socket).
    Datagram,
}

/// A compiled sink on (a duplicate of) the caller's descriptor. A failure is kept (its errno)
/// for the caller to report; `stop_on_error`: no more output after the first.
#[derive(Debug)]
pub struct NativeSink {
    fd: OwnedFd,
    layout: Layout,
    transport: Transport,
    stop_on_error: bool,
    stopped: bool,
    text: String,
    /// errno of each failure since the caller last took them (at most a few kept).
    pub errors: Vec<i32>,
}

/// Failures kept between two takes: enough to report, bounded if every send fails.
const ERRORS_KEPT: usize = 8;

impl NativeSink {
    pub fn new(
        fd: RawFd,
        layout: Layout,
        transport: Transport,
        stop_on_error: bool,
    ) -> CoreResult<Self> {
        Ok(NativeSink {
            fd: duplicate(fd)?,
            layout,
            transport,
            stop_on_error,
            stopped: false,
            text: String::with_capacity(512),
            errors: Vec::new(),
        })
    }

    /// Formats and writes one estimate.
    pub fn write(&mut self, row: &Row<'_>) {
        if self.stopped {
            return;
        }
        self.text.clear();
        self.layout.write(&mut self.text, row);
        if let Err(errno) = self.put() {
            if self.errors.len() < ERRORS_KEPT {
                self.errors.push(errno);
            }
            self.stopped = self.stop_on_error;
        }
    }

    fn put(&self) -> Result<(), i32> {
        let mut bytes = self.text.as_bytes();
        let fd = self.fd.as_raw_fd();
        loop {
            // SAFETY: `bytes` is valid for reads of its length.
            let n = unsafe {
                match self.transport {
                    Transport::Write => libc::write(fd, bytes.as_ptr().cast(), bytes.len()),
                    Transport::Datagram => libc::send(fd, bytes.as_ptr().cast(), bytes.len(), 0),
                }
            };
            if n < 0 {
                let errno = std::io::Error::last_os_error().raw_os_error().unwrap_or(0);
                if errno == libc::EINTR {
                    continue;
                }
                return Err(errno);
            }
            let n = n as usize;
            if self.transport == Transport::Datagram || n >= bytes.len() {
                return Ok(());
            }
            if n == 0 {
                return Err(libc::ENOSPC);
            }
            bytes = &bytes[n..];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{RangerParams, Stages};
    use crate::testing::rover_ranger;

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn rows_and_objects_spell_values_as_python_does() {
        let mut ranger = rover_ranger(Stages::ABCD, RangerParams::defaults(2), 0);
        let cir = crate::testing::moving_target_captures(1).remove(0);
        let output = ranger.process(&cir, 10.0, 5, 0.0).unwrap();
        let row = Row {
            output: &output,
            device_id: 7,
            arrival_s: f64::NAN,
        };
        let cols = names(&[
            "t_s",
            "channel",
            "detected",
            "distance_m",
            "device_id",
            "arrival_s",
        ]);
        let mut text = String::new();
        Layout::new(Format::CsvRow, &cols)
            .unwrap()
            .write(&mut text, &row);
        let det = if output.detected { "1" } else { "0" };
        let d = crate::float_text::repr(output.distance_m);
        assert_eq!(text, format!("0.0,5,{det},{d},7,nan\n"));
        text.clear();
        Layout::new(Format::Json, &cols)
            .unwrap()
            .write(&mut text, &row);
        let det = if output.detected { "true" } else { "false" };
        let d = if output.distance_m.is_finite() {
            d
        } else {
            "null".into()
        };
        let want = format!(
            "{{\"t_s\":0.0,\"channel\":5,\"detected\":{det},\"distance_m\":{d},\
             \"device_id\":7,\"arrival_s\":null}}"
        );
        assert_eq!(text, want);
        assert!(Layout::new(Format::Json, &names(&["nope"])).is_err());
    }
}
