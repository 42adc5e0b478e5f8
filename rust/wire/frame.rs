//! Frame layout of wire format v1: parse a decoded frame, build one.
//!
//! ```text
//! 0  u8[2] magic "UW"   2 u8 version (1)   3 u8 kind   4 u32 sequence   8 body   end-4 u32 CRC-32C
//! ```
//! Capture body (kind 1), offsets from the frame start: 8 device id, 9 channel, 10 sample
//! format, 11 flags, 12 u64 RX timestamp (40-bit device time), 20 u16 first-path index (10.6
//! fixed point), 22 u16 window start, 24 u16 m, 26 u16 preamble symbols, 28 samples.

use super::crc::crc32c;
use super::samples::{pack, SampleFormat};
use crate::{Complex32, CoreError, CoreResult};

pub const MAGIC: [u8; 2] = [0x55, 0x57];
pub const VERSION: u8 = 1;
/// Magic, version, kind, sequence.
pub const HEADER_LEN: usize = 8;
pub const CRC_LEN: usize = 4;
/// The shortest frame: a header and a CRC, no body.
pub const MIN_FRAME_LEN: usize = HEADER_LEN + CRC_LEN;
/// Longest frame before COBS encoding.
pub const MAX_FRAME_LEN: usize = 8192;
/// Offset of the first sample in a capture frame.
pub const CAPTURE_SAMPLES_AT: usize = 28;
/// Frame length of a status frame (u8 device id, three u32 counters).
pub const STATUS_FRAME_LEN: usize = HEADER_LEN + 13 + CRC_LEN;
/// Flag bit 0: the first-path index is valid.
pub const FLAG_FP_VALID: u8 = 1;
/// Flag bit 1: samples from the STS accumulator (else Ipatov).
pub const FLAG_STS: u8 = 2;
/// The RX timestamp is 40 bits of device time.
pub const RX_TIMESTAMP_MASK: u64 = (1 << 40) - 1;

/// The kind byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameKind {
    Capture = 1,
    Hello = 2,
    Status = 3,
    LogHeader = 4,
}

impl FrameKind {
    pub fn from_byte(b: u8) -> Option<Self> {
        match b {
            1 => Some(FrameKind::Capture),
            2 => Some(FrameKind::Hello),
            3 => Some(FrameKind::Status),
            4 => Some(FrameKind::LogHeader),
            _ => None,
        }
    }
}

/// The fixed fields of a capture frame (everything but the sequence number and the samples).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CaptureHeader {
    pub device_id: u8,
    pub channel: u8,
    pub format: SampleFormat,
    pub flags: u8,
    /// 40-bit device time, units of 1/(128 x 499.2 MHz).
    pub rx_timestamp: u64,
    /// Accumulator index of the first path, 10.6 fixed point (1/64 sample).
    pub first_path_index: u16,
    /// Accumulator index of the first sample sent.
    pub window_start: u16,
    /// Number of complex samples sent.
    pub n_samples: u16,
    pub preamble_symbols: u16,
}

impl CaptureHeader {
    /// Frame length of a capture with this header.
    pub fn frame_len(&self) -> usize {
        CAPTURE_SAMPLES_AT + usize::from(self.n_samples) * self.format.bytes_per_sample() + CRC_LEN
    }

    /// First-path index relative to the window, samples: `first_path_index / 64 - window_start`,
    /// NaN when flag bit 0 is clear.
    pub fn fp_index(&self) -> f64 {
        if self.flags & FLAG_FP_VALID == 0 {
            return f64::NAN;
        }
        f64::from(self.first_path_index) / 64.0 - f64::from(self.window_start)
    }
}

/// One intact frame, borrowing its variable parts from the decoded bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Frame<'a> {
    Capture {
        seq: u32,
        header: CaptureHeader,
        samples: &'a [u8],
    },
    Hello {
        seq: u32,
        device_id: u8,
        chip_id: u32,
        firmware: &'a [u8],
    },
    Status {
        seq: u32,
        device_id: u8,
        captures_read: u32,
        captures_dropped: u32,
        rx_errors: u32,
    },
    LogHeader {
        seq: u32,
        json: &'a [u8],
    },
}

/// Why a decoded frame was refused. The checks run in this order: length below the minimum,
/// above the maximum, CRC (a frame shorter than its own header says is truncated, any other
/// CRC failure is corruption), magic, version, kind, body length, field values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameFault {
    Truncated,
    Crc,
    Magic,
    Version(u8),
    Kind(u8),
    Length,
    Field,
}

#[inline(always)]
fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

#[inline(always)]
fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// The length a frame's header and body say it has (`None` when they do not say: unknown
/// magic, version, kind or sample format). A frame too short to hold its length field is
/// given the shortest length its kind can have.
fn implied_len(f: &[u8]) -> Option<usize> {
    if f.len() < HEADER_LEN || f[0..2] != MAGIC || f[2] != VERSION {
        return None;
    }
    let at_least = |need: usize, len: &dyn Fn() -> Option<usize>| {
        if f.len() < need {
            Some(need + CRC_LEN)
        } else {
            len()
        }
    };
    match FrameKind::from_byte(f[3])? {
        FrameKind::Capture => at_least(CAPTURE_SAMPLES_AT, &|| {
            let format = SampleFormat::from_byte(f[10])?;
            Some(
                CAPTURE_SAMPLES_AT
                    + usize::from(u16_at(f, 24)) * format.bytes_per_sample()
                    + CRC_LEN,
            )
        }),
        FrameKind::Hello => at_least(14, &|| Some(14 + usize::from(f[13]) + CRC_LEN)),
        FrameKind::Status => Some(STATUS_FRAME_LEN),
        FrameKind::LogHeader => at_least(9, &|| Some(9 + usize::from(f[8]) + CRC_LEN)),
    }
}

/// Parses one decoded frame (COBS already removed).
pub fn parse(f: &[u8]) -> Result<Frame<'_>, FrameFault> {
    if f.len() < MIN_FRAME_LEN {
        return Err(FrameFault::Truncated);
    }
    if f.len() > MAX_FRAME_LEN {
        return Err(FrameFault::Length);
    }
    let end = f.len() - CRC_LEN;
    if crc32c(&f[..end]) != u32_at(f, end) {
        return Err(match implied_len(f) {
            Some(n) if n > f.len() => FrameFault::Truncated,
            _ => FrameFault::Crc,
        });
    }
    if f[0..2] != MAGIC {
        return Err(FrameFault::Magic);
    }
    if f[2] != VERSION {
        return Err(FrameFault::Version(f[2]));
    }
    let kind = FrameKind::from_byte(f[3]).ok_or(FrameFault::Kind(f[3]))?;
    if implied_len(f) != Some(f.len()) {
        // an unknown sample format leaves the length unknown: a field fault, not a length one
        let unknown_format = kind == FrameKind::Capture
            && f.len() >= CAPTURE_SAMPLES_AT
            && SampleFormat::from_byte(f[10]).is_none();
        return Err(if unknown_format {
            FrameFault::Field
        } else {
            FrameFault::Length
        });
    }
    let seq = u32_at(f, 4);
    Ok(match kind {
        FrameKind::Capture => parse_capture(f, seq, end)?,
        FrameKind::Hello => Frame::Hello {
            seq,
            device_id: f[8],
            chip_id: u32_at(f, 9),
            firmware: &f[14..end],
        },
        FrameKind::Status => Frame::Status {
            seq,
            device_id: f[8],
            captures_read: u32_at(f, 9),
            captures_dropped: u32_at(f, 13),
            rx_errors: u32_at(f, 17),
        },
        FrameKind::LogHeader => Frame::LogHeader {
            seq,
            json: &f[9..end],
        },
    })
}

fn parse_capture(f: &[u8], seq: u32, end: usize) -> Result<Frame<'_>, FrameFault> {
    let format = SampleFormat::from_byte(f[10]).ok_or(FrameFault::Field)?;
    let rx_timestamp = u64::from_le_bytes(f[12..20].try_into().map_err(|_| FrameFault::Length)?);
    if rx_timestamp & !RX_TIMESTAMP_MASK != 0 {
        return Err(FrameFault::Field);
    }
    let header = CaptureHeader {
        device_id: f[8],
        channel: f[9],
        format,
        flags: f[11],
        rx_timestamp,
        first_path_index: u16_at(f, 20),
        window_start: u16_at(f, 22),
        n_samples: u16_at(f, 24),
        preamble_symbols: u16_at(f, 26),
    };
    Ok(Frame::Capture {
        seq,
        header,
        samples: &f[CAPTURE_SAMPLES_AT..end],
    })
}

// ------------------------------------------------------------------------------------ builders

fn begin(out: &mut Vec<u8>, kind: FrameKind, seq: u32) -> usize {
    let start = out.len();
    out.extend_from_slice(&MAGIC);
    out.push(VERSION);
    out.push(kind as u8);
    out.extend_from_slice(&seq.to_le_bytes());
    start
}

fn finish(out: &mut Vec<u8>, start: usize) {
    let crc = crc32c(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
}

fn short_text<'a>(name: &'static str, text: &'a str) -> CoreResult<&'a [u8]> {
    let b = text.as_bytes();
    if b.len() > 255 {
        return Err(CoreError::invalid(name, "at most 255 UTF-8 bytes", b.len()));
    }
    Ok(b)
}

/// Appends one capture frame (unencoded) to `out`.
pub fn build_capture(
    out: &mut Vec<u8>,
    seq: u32,
    header: &CaptureHeader,
    samples: &[Complex32],
) -> CoreResult<()> {
    crate::check_len("samples", usize::from(header.n_samples), samples.len())?;
    if header.frame_len() > MAX_FRAME_LEN {
        return Err(CoreError::invalid(
            "n_samples",
            format!("a frame of at most {MAX_FRAME_LEN} bytes"),
            format!("{} bytes", header.frame_len()),
        ));
    }
    if header.rx_timestamp > RX_TIMESTAMP_MASK {
        return Err(CoreError::invalid(
            "rx_timestamp",
            "a 40-bit device time",
            header.rx_timestamp,
        ));
    }
    let start = begin(out, FrameKind::Capture, seq);
    out.extend_from_slice(&[
        header.device_id,
        header.channel,
        header.format as u8,
        header.flags,
    ]);
    out.extend_from_slice(&header.rx_timestamp.to_le_bytes());
    for v in [
        header.first_path_index,
        header.window_start,
        header.n_samples,
        header.preamble_symbols,
    ] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    if let Err(e) = pack(header.format, samples, out) {
        out.truncate(start);
        return Err(e);
    }
    finish(out, start);
    Ok(())
}

/// Appends one hello frame to `out`.
pub fn build_hello(
    out: &mut Vec<u8>,
    seq: u32,
    device_id: u8,
    chip_id: u32,
    firmware: &str,
) -> CoreResult<()> {
    let name = short_text("firmware", firmware)?;
    let start = begin(out, FrameKind::Hello, seq);
    out.push(device_id);
    out.extend_from_slice(&chip_id.to_le_bytes());
    out.push(name.len() as u8);
    out.extend_from_slice(name);
    finish(out, start);
    Ok(())
}

/// Appends one status frame to `out`.
pub fn build_status(out: &mut Vec<u8>, seq: u32, device_id: u8, counts: [u32; 3]) {
    let start = begin(out, FrameKind::Status, seq);
    out.push(device_id);
    for c in counts {
        out.extend_from_slice(&c.to_le_bytes());
    }
    finish(out, start);
}

/// Appends one log-header frame (kind 4) holding `json` to `out`.
pub fn build_log_header(out: &mut Vec<u8>, seq: u32, json: &str) -> CoreResult<()> {
    let text = short_text("json", json)?;
    let start = begin(out, FrameKind::LogHeader, seq);
    out.push(text.len() as u8);
    out.extend_from_slice(text);
    finish(out, start);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(n: u16, format: SampleFormat) -> CaptureHeader {
        CaptureHeader {
            device_id: 3,
            channel: 9,
            format,
            flags: FLAG_FP_VALID,
            rx_timestamp: RX_TIMESTAMP_MASK - 5,
            first_path_index: 745 * 64 + 16,
            window_start: 740,
            n_samples: n,
            preamble_symbols: 64,
        }
    }

    #[test]
    fn capture_of_50_int24_samples_is_332_bytes() {
        let h = header(50, SampleFormat::Int24);
        let mut out = Vec::new();
        build_capture(&mut out, 7, &h, &vec![Complex32::new(1.0, -2.0); 50]).unwrap();
        assert_eq!(out.len(), 332);
        assert_eq!(h.fp_index(), 5.25);
        match parse(&out).unwrap() {
            Frame::Capture {
                seq,
                header,
                samples,
            } => {
                assert_eq!((seq, header), (7, h));
                assert_eq!(samples.len(), 300);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn every_fault_kind_is_told_apart() {
        let mut ok = Vec::new();
        build_capture(
            &mut ok,
            1,
            &header(4, SampleFormat::Int16),
            &[Complex32::new(0.0, 0.0); 4],
        )
        .unwrap();
        let refit = |mut f: Vec<u8>| {
            let end = f.len() - 4;
            let crc = crc32c(&f[..end]);
            f[end..].copy_from_slice(&crc.to_le_bytes());
            f
        };
        let mut flipped = ok.clone();
        flipped[30] ^= 4;
        assert_eq!(parse(&flipped), Err(FrameFault::Crc));
        assert_eq!(parse(&ok[..20]), Err(FrameFault::Truncated));
        assert_eq!(parse(&ok[..5]), Err(FrameFault::Truncated));
        let mut f = ok.clone();
        f[0] = b'X';
        assert_eq!(parse(&refit(f)), Err(FrameFault::Magic));
        let mut f = ok.clone();
        f[2] = 2;
        assert_eq!(parse(&refit(f)), Err(FrameFault::Version(2)));
        let mut f = ok.clone();
        f[3] = 9;
        assert_eq!(parse(&refit(f)), Err(FrameFault::Kind(9)));
        let mut f = ok.clone();
        f[24] = 3; // m = 3 but 4 samples sent
        assert_eq!(parse(&refit(f)), Err(FrameFault::Length));
        let mut f = ok.clone();
        f[10] = 7;
        assert_eq!(parse(&refit(f)), Err(FrameFault::Field));
        let mut f = ok.clone();
        f[17] = 1; // bit 40 of the timestamp
        assert_eq!(parse(&refit(f)), Err(FrameFault::Field));
        assert_eq!(
            parse(&vec![0u8; MAX_FRAME_LEN + 1]),
            Err(FrameFault::Length)
        );
    }

    #[test]
    fn hello_status_and_log_header_round_trip() {
        let mut out = Vec::new();
        build_hello(&mut out, 0, 1, 0xDECA_0302, "uwbphase-fw 1.2.0").unwrap();
        assert_eq!(
            parse(&out),
            Ok(Frame::Hello {
                seq: 0,
                device_id: 1,
                chip_id: 0xDECA_0302,
                firmware: b"uwbphase-fw 1.2.0"
            })
        );
        out.clear();
        build_status(&mut out, 9, 2, [10, 1, 0]);
        assert_eq!(out.len(), STATUS_FRAME_LEN);
        assert!(matches!(
            parse(&out),
            Ok(Frame::Status {
                seq: 9,
                device_id: 2,
                captures_read: 10,
                captures_dropped: 1,
                rx_errors: 0
            })
        ));
        out.clear();
        build_log_header(&mut out, 0, "{\"a\":1}").unwrap();
        assert_eq!(
            parse(&out),
            Ok(Frame::LogHeader {
                seq: 0,
                json: b"{\"a\":1}"
            })
        );
        assert!(build_log_header(&mut out, 0, &"x".repeat(256)).is_err());
    }

    #[test]
    fn builder_refuses_what_the_format_cannot_carry() {
        let mut out = Vec::new();
        let mut h = header(2000, SampleFormat::Float32);
        assert!(build_capture(&mut out, 0, &h, &vec![Complex32::new(0.0, 0.0); 2000]).is_err());
        h.n_samples = 1;
        h.rx_timestamp = 1 << 40;
        assert!(build_capture(&mut out, 0, &h, &[Complex32::new(0.0, 0.0)]).is_err());
        h.rx_timestamp = 0;
        h.format = SampleFormat::Int16;
        assert!(build_capture(&mut out, 0, &h, &[Complex32::new(0.5, 0.0)]).is_err());
        assert!(out.is_empty());
        assert!(build_capture(&mut out, 0, &h, &[]).is_err());
    }
}
