//! Complex sample formats of a capture frame, unpacked to complex64.
//!
//! Each complex sample is `re` then `im`, little-endian:
//! - int16: two `i16` (4 bytes);
//! - int24: two 24-bit two's-complement integers, 3 bytes each, as the DW3000 accumulator
//!   stores them (6 bytes): `v = sign_extend(b0 | b1 << 8 | b2 << 16)`;
//! - float32: two IEEE-754 `f32` (8 bytes).
//!
//! Integers up to 2^24 are exact in `f32`, so every format unpacks to complex64 without loss.

use crate::{Complex32, CoreError, CoreResult};

/// The sample format byte of a capture frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleFormat {
    Int16 = 1,
    Int24 = 2,
    Float32 = 3,
}

impl SampleFormat {
    /// The format of a format byte, `None` if unknown.
    pub fn from_byte(b: u8) -> Option<Self> {
        match b {
            1 => Some(SampleFormat::Int16),
            2 => Some(SampleFormat::Int24),
            3 => Some(SampleFormat::Float32),
            _ => None,
        }
    }

    /// Bytes per complex sample.
    pub const fn bytes_per_sample(self) -> usize {
        match self {
            SampleFormat::Int16 => 4,
            SampleFormat::Int24 => 6,
            SampleFormat::Float32 => 8,
        }
    }
}

#[inline(always)]
fn i24(b: &[u8]) -> f32 {
    // shift the 24-bit value into the top of an i32 and back: arithmetic shift sign-extends
    ((i32::from(b[0]) << 8 | i32::from(b[1]) << 16 | i32::from(b[2]) << 24) >> 8) as f32
}

/// Unpacks `bytes` (exactly `out.len()` samples of `format`) into `out`.
pub fn unpack(format: SampleFormat, bytes: &[u8], out: &mut [Complex32]) -> CoreResult<()> {
    crate::check_len(
        "samples",
        out.len() * format.bytes_per_sample(),
        bytes.len(),
    )?;
    match format {
        SampleFormat::Int16 => {
            for (z, b) in out.iter_mut().zip(bytes.chunks_exact(4)) {
                let re = i16::from_le_bytes([b[0], b[1]]);
                let im = i16::from_le_bytes([b[2], b[3]]);
                *z = Complex32::new(f32::from(re), f32::from(im));
            }
        }
        SampleFormat::Int24 => {
            for (z, b) in out.iter_mut().zip(bytes.chunks_exact(6)) {
                *z = Complex32::new(i24(&b[0..3]), i24(&b[3..6]));
            }
        }
        SampleFormat::Float32 => {
            for (z, b) in out.iter_mut().zip(bytes.chunks_exact(8)) {
                let re = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                let im = f32::from_le_bytes([b[4], b[5], b[6], b[7]]);
                *z = Complex32::new(re, im);
            }
        }
    }
    Ok(())
}

/// The integer a sample component must be to be sent as an integer format: exact, in range.
fn as_int(x: f32, lo: i32, hi: i32, format: &'static str) -> CoreResult<i32> {
    if x.fract() == 0.0 && x >= lo as f32 && x <= hi as f32 {
        Ok(x as i32)
    } else {
        Err(CoreError::invalid(
            "samples",
            format!("integers in [{lo}, {hi}] for {format}"),
            x,
        ))
    }
}

/// Appends `samples` packed in `format` to `out`. Integer formats take samples whose parts are
/// integers in the format's range (round and clip before), and refuse any other value.
pub fn pack(format: SampleFormat, samples: &[Complex32], out: &mut Vec<u8>) -> CoreResult<()> {
    out.reserve(samples.len() * format.bytes_per_sample());
    for z in samples {
        match format {
            SampleFormat::Int16 => {
                for x in [z.re, z.im] {
                    let v = as_int(x, i16::MIN.into(), i16::MAX.into(), "int16")?;
                    out.extend_from_slice(&(v as i16).to_le_bytes());
                }
            }
            SampleFormat::Int24 => {
                for x in [z.re, z.im] {
                    let v = as_int(x, -(1 << 23), (1 << 23) - 1, "int24")?;
                    out.extend_from_slice(&v.to_le_bytes()[..3]);
                }
            }
            SampleFormat::Float32 => {
                out.extend_from_slice(&z.re.to_le_bytes());
                out.extend_from_slice(&z.im.to_le_bytes());
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn int24_sign_extension_and_byte_order() {
        let bytes = [0xFF, 0xFF, 0x7F, 0x00, 0x00, 0x80];
        let mut out = [Complex32::new(0.0, 0.0)];
        unpack(SampleFormat::Int24, &bytes, &mut out).unwrap();
        assert_eq!(out[0], Complex32::new(8_388_607.0, -8_388_608.0));
        let bytes = [0xFF, 0xFF, 0xFF, 0x01, 0x00, 0x00];
        unpack(SampleFormat::Int24, &bytes, &mut out).unwrap();
        assert_eq!(out[0], Complex32::new(-1.0, 1.0));
    }

    #[test]
    fn pack_unpack_round_trip_every_format() {
        let s = [
            Complex32::new(-32768.0, 32767.0),
            Complex32::new(0.0, -1.0),
            Complex32::new(123.0, -4567.0),
        ];
        for f in [
            SampleFormat::Int16,
            SampleFormat::Int24,
            SampleFormat::Float32,
        ] {
            let mut bytes = Vec::new();
            pack(f, &s, &mut bytes).unwrap();
            assert_eq!(bytes.len(), s.len() * f.bytes_per_sample());
            let mut out = [Complex32::new(0.0, 0.0); 3];
            unpack(f, &bytes, &mut out).unwrap();
            assert_eq!(out, s);
        }
    }

    #[test]
    fn integer_formats_refuse_values_they_cannot_hold() {
        let mut out = Vec::new();
        assert!(pack(
            SampleFormat::Int16,
            &[Complex32::new(32768.0, 0.0)],
            &mut out
        )
        .is_err());
        assert!(pack(SampleFormat::Int24, &[Complex32::new(0.5, 0.0)], &mut out).is_err());
        assert!(pack(
            SampleFormat::Int24,
            &[Complex32::new(f32::NAN, 0.0)],
            &mut out
        )
        .is_err());
        let mut z = [Complex32::new(0.0, 0.0)];
        assert!(unpack(SampleFormat::Int16, &[0, 0, 0], &mut z).is_err());
    }
}
