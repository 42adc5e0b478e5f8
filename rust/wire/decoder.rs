//! The decoder: bytes of a stream (or datagrams) in, intact captures and device events out,
//! every fault counted.
//!
//! Per piece: COBS decode, [`frame::parse`], then the sequence check of its device, then, for
//! a capture, the samples unpacked to complex64 and the device time unwrapped to `t_s`.
//! Captures are appended column by column to a caller-owned [`Decoded`], so a loop that clears
//! and reuses it allocates nothing once its vectors have grown.

use super::cobs::{self, CobsFault};
use super::counters::WireCounters;
use super::deframer::{Deframer, Piece};
use super::frame::{self, CaptureHeader, Frame, FrameFault};
use super::samples::unpack;
use super::time::DeviceClock;
use crate::Complex32;

/// A sequence number at most this far behind its device's last one is a late (reordered)
/// frame; further back, the device restarted.
pub const REORDER_WINDOW: u32 = 1024;

/// Something a device (or a log) said that is not a capture.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Hello {
        seq: u32,
        device_id: u8,
        chip_id: u32,
        firmware: String,
    },
    Status {
        seq: u32,
        device_id: u8,
        captures_read: u32,
        captures_dropped: u32,
        rx_errors: u32,
    },
    LogHeader {
        json: String,
    },
    /// The first frame seen of a protocol version other than 1 (its frames are counted and
    /// skipped).
    Version {
        version: u8,
    },
}

/// Captures decoded so far, one entry per capture in every column; capture `k`'s samples are
/// `samples[offsets[k]..offsets[k] + n_samples[k]]`.
#[derive(Debug, Clone, Default)]
pub struct Decoded {
    pub seq: Vec<u32>,
    pub device_id: Vec<u8>,
    pub channel: Vec<u8>,
    pub flags: Vec<u8>,
    pub format: Vec<u8>,
    pub rx_timestamp: Vec<u64>,
    pub t_s: Vec<f64>,
    pub fp_index: Vec<f64>,
    pub first_path_index: Vec<u16>,
    pub window_start: Vec<u16>,
    pub n_samples: Vec<u16>,
    pub preamble_symbols: Vec<u16>,
    pub arrival_s: Vec<f64>,
    pub offsets: Vec<usize>,
    pub samples: Vec<Complex32>,
    pub events: Vec<Event>,
}

impl Decoded {
    pub fn len(&self) -> usize {
        self.seq.len()
    }

    pub fn is_empty(&self) -> bool {
        self.seq.is_empty()
    }

    /// Empties every column, keeping the capacity.
    pub fn clear(&mut self) {
        self.seq.clear();
        self.device_id.clear();
        self.channel.clear();
        self.flags.clear();
        self.format.clear();
        self.rx_timestamp.clear();
        self.t_s.clear();
        self.fp_index.clear();
        self.first_path_index.clear();
        self.window_start.clear();
        self.n_samples.clear();
        self.preamble_symbols.clear();
        self.arrival_s.clear();
        self.offsets.clear();
        self.samples.clear();
        self.events.clear();
    }

    /// Samples of capture `k`.
    pub fn cir(&self, k: usize) -> &[Complex32] {
        let start = self.offsets[k];
        &self.samples[start..start + usize::from(self.n_samples[k])]
    }
}

/// Streaming decoder of wire format v1.
#[derive(Debug)]
pub struct Decoder {
    deframer: Deframer,
    state: State,
}

#[derive(Debug)]
struct State {
    scratch: Vec<u8>,
    counters: WireCounters,
    last_seq: Vec<Option<u32>>,
    clocks: Vec<DeviceClock>,
    versions_seen: [bool; 256],
    /// Host time a log header gave for the next capture (NaN when none).
    marked_host_s: f64,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    pub fn new() -> Self {
        Decoder {
            deframer: Deframer::new(),
            state: State {
                scratch: Vec::with_capacity(frame::MAX_FRAME_LEN),
                counters: WireCounters::default(),
                last_seq: vec![None; 256],
                clocks: vec![DeviceClock::new(); 256],
                versions_seen: [false; 256],
                marked_host_s: f64::NAN,
            },
        }
    }

    pub fn counters(&self) -> WireCounters {
        self.state.counters
    }

    /// Bytes of an unfinished frame waiting for their delimiter.
    pub fn pending_bytes(&self) -> usize {
        self.deframer.pending()
    }

    /// Feeds stream bytes (COBS frames, each ended by `0x00`) that arrived at host time
    /// `arrival_s` (seconds, any origin; NaN if unknown); appends what they complete to `out`.
    pub fn feed(&mut self, data: &[u8], arrival_s: f64, out: &mut Decoded) {
        self.state.counters.bytes += data.len() as u64;
        let state = &mut self.state;
        self.deframer
            .push(data, |piece| state.piece(piece, arrival_s, out));
    }

    /// The stream ended: its unterminated tail is decoded if it is an intact frame, else
    /// counted as one truncated frame.
    pub fn finish(&mut self, out: &mut Decoded) {
        let state = &mut self.state;
        self.deframer
            .finish(|piece| state.piece(piece, f64::NAN, out));
    }

    /// Feeds one datagram (one unencoded frame).
    pub fn feed_datagram(&mut self, data: &[u8], arrival_s: f64, out: &mut Decoded) {
        self.state.counters.bytes += data.len() as u64;
        match frame::parse(data) {
            Ok(f) => self.state.accept(f, arrival_s, out),
            Err(fault) => self.state.count_fault(fault, false, out),
        }
    }
}

impl State {
    fn piece(&mut self, piece: Piece<'_>, arrival_s: f64, out: &mut Decoded) {
        let (bytes, at_end) = match piece {
            Piece::Frame { bytes, at_end } => (bytes, at_end),
            Piece::Oversize => {
                self.counters.length += 1;
                return;
            }
        };
        let mut scratch = std::mem::take(&mut self.scratch);
        match cobs::decode_into(bytes, &mut scratch) {
            Ok(()) => match frame::parse(&scratch) {
                Ok(f) => self.accept(f, arrival_s, out),
                Err(fault) => self.count_fault(fault, at_end, out),
            },
            Err(CobsFault::Overrun | CobsFault::ZeroCode) => {
                self.count_fault(FrameFault::Truncated, at_end, out)
            }
        }
        self.scratch = scratch;
    }

    fn count_fault(&mut self, fault: FrameFault, at_end: bool, out: &mut Decoded) {
        let c = &mut self.counters;
        if at_end {
            // the torn tail of a stream: whatever it looks like, it was cut
            c.truncated += 1;
            return;
        }
        match fault {
            FrameFault::Truncated => c.truncated += 1,
            FrameFault::Crc => c.crc += 1,
            FrameFault::Magic => c.magic += 1,
            FrameFault::Version(v) => {
                c.version += 1;
                if !self.versions_seen[usize::from(v)] {
                    self.versions_seen[usize::from(v)] = true;
                    out.events.push(Event::Version { version: v });
                }
            }
            FrameFault::Kind(_) => c.kind += 1,
            FrameFault::Length => c.length += 1,
            FrameFault::Field => c.field += 1,
        }
    }

    /// Whether a frame's sequence number lets it through (it is not a duplicate or late).
    fn in_sequence(&mut self, device: u8, seq: u32, restart: bool) -> bool {
        let slot = &mut self.last_seq[usize::from(device)];
        let c = &mut self.counters;
        let Some(last) = *slot else {
            *slot = Some(seq);
            return true;
        };
        // d = seq - last mod 2^32: 1 in order, 0 repeated, small positive a gap, "negative" late
        let d = seq.wrapping_sub(last);
        if restart {
            // a hello: the device (re)started its sequence, no gap to count
        } else if d == 0 {
            c.duplicates += 1;
            return false;
        } else if d.wrapping_neg() <= REORDER_WINDOW {
            c.reordered += 1;
            return false;
        } else if d > 1 && d < 1 << 31 {
            c.seq_gaps += 1;
            c.frames_missing += u64::from(d - 1);
        } else if d >= 1 << 31 {
            c.restarts += 1;
        }
        *slot = Some(seq);
        true
    }

    fn accept(&mut self, f: Frame<'_>, arrival_s: f64, out: &mut Decoded) {
        match f {
            Frame::Capture {
                seq,
                header,
                samples,
            } => self.accept_capture(seq, &header, samples, arrival_s, out),
            Frame::Hello {
                seq,
                device_id,
                chip_id,
                firmware,
            } => {
                self.in_sequence(device_id, seq, true);
                self.counters.frames += 1;
                self.counters.hellos += 1;
                out.events.push(Event::Hello {
                    seq,
                    device_id,
                    chip_id,
                    firmware: String::from_utf8_lossy(firmware).into_owned(),
                });
            }
            Frame::Status {
                seq,
                device_id,
                captures_read,
                captures_dropped,
                rx_errors,
            } => {
                if !self.in_sequence(device_id, seq, false) {
                    return;
                }
                self.counters.frames += 1;
                self.counters.statuses += 1;
                out.events.push(Event::Status {
                    seq,
                    device_id,
                    captures_read,
                    captures_dropped,
                    rx_errors,
                });
            }
            Frame::LogHeader { json, .. } => self.accept_log_header(json, out),
        }
    }

    fn accept_capture(
        &mut self,
        seq: u32,
        header: &CaptureHeader,
        samples: &[u8],
        arrival_s: f64,
        out: &mut Decoded,
    ) {
        if !self.in_sequence(header.device_id, seq, false) {
            return;
        }
        let n = usize::from(header.n_samples);
        let start = out.samples.len();
        out.samples.resize(start + n, Complex32::new(0.0, 0.0));
        if unpack(header.format, samples, &mut out.samples[start..]).is_err() {
            // parse checked the length already; kept as a fault rather than a panic
            out.samples.truncate(start);
            self.counters.length += 1;
            return;
        }
        // a log header's host time stands for the arrival of the next capture
        let arrival = if arrival_s.is_finite() {
            arrival_s
        } else {
            std::mem::replace(&mut self.marked_host_s, f64::NAN)
        };
        let t_s = self.clocks[usize::from(header.device_id)].unwrap(header.rx_timestamp, arrival);
        self.counters.frames += 1;
        self.counters.captures += 1;
        out.seq.push(seq);
        out.device_id.push(header.device_id);
        out.channel.push(header.channel);
        out.flags.push(header.flags);
        out.format.push(header.format as u8);
        out.rx_timestamp.push(header.rx_timestamp);
        out.t_s.push(t_s);
        out.fp_index.push(header.fp_index());
        out.first_path_index.push(header.first_path_index);
        out.window_start.push(header.window_start);
        out.n_samples.push(header.n_samples);
        out.preamble_symbols.push(header.preamble_symbols);
        out.arrival_s.push(arrival);
        out.offsets.push(start);
    }

    fn accept_log_header(&mut self, json: &[u8], out: &mut Decoded) {
        self.counters.frames += 1;
        self.counters.log_headers += 1;
        let json = String::from_utf8_lossy(json).into_owned();
        if let Some(t) = json_number(&json, "host_time_unix_s")
            .or_else(|| json_number(&json, "host_start_unix_s"))
        {
            self.marked_host_s = t;
        }
        out.events.push(Event::LogHeader { json });
    }
}

/// The number after `"key":` in a flat JSON object, if it is there and finite. Enough for
/// the host clock fields of the log header, which the host itself writes.
fn json_number(json: &str, key: &str) -> Option<f64> {
    let quoted = format!("\"{key}\"");
    let at = json.find(&quoted)? + quoted.len();
    let rest = json[at..].trim_start().strip_prefix(':')?.trim_start();
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')))
        .unwrap_or(rest.len());
    rest[..end].parse::<f64>().ok().filter(|v| v.is_finite())
}

#[cfg(test)]
mod tests;
