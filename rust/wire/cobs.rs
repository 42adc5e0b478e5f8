//! Consistent-overhead byte stuffing (Cheshire and Baker 1999): the encoded frame holds no
//! `0x00`, so one `0x00` can end it and a reader that lost its place finds the next frame at the
//! next `0x00`.
//!
//! Encoding: the frame is cut at each zero byte (and after every 254 non-zero bytes); each run
//! of `k` non-zero bytes is sent as the code byte `k + 1` followed by the run. A code below
//! `0xFF` stands for its run plus one zero byte, except at the very end of the frame; `0xFF`
//! stands for 254 bytes and no zero. Overhead: at most one byte per 254, plus one.
//!
//! Written here rather than taken from the `cobs` crate: the deframer hands complete pieces
//! (already split at `0x00`) to [`decode_into`], which must report a piece whose last code runs
//! past its end (a truncated frame) instead of failing on it, and the decode must reuse one
//! buffer (no allocation per frame).

/// Largest encoded length of a frame of `n` bytes (without the trailing `0x00`).
pub const fn max_encoded_len(n: usize) -> usize {
    n + n / 254 + 1
}

/// Appends the COBS encoding of `src` to `out`, followed by the `0x00` delimiter.
pub fn encode_into(src: &[u8], out: &mut Vec<u8>) {
    out.reserve(max_encoded_len(src.len()) + 1);
    let mut code_at = out.len();
    out.push(0);
    let mut code: u8 = 1;
    let mut open = true;
    for (k, &b) in src.iter().enumerate() {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
            continue;
        }
        out.push(b);
        code += 1;
        if code == 0xFF {
            // a full 254-byte block; the next block opens only if bytes follow (canonical form)
            out[code_at] = code;
            open = k + 1 < src.len();
            if open {
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    if open {
        out[code_at] = code;
    }
    out.push(0);
}

/// What went wrong decoding one piece.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CobsFault {
    /// The last code byte promises more bytes than the piece holds (the frame was cut short
    /// or a code byte was corrupted).
    Overrun,
    /// A code byte of `0x00` (cannot happen for pieces split at zeros; kept for callers that
    /// hand arbitrary bytes).
    ZeroCode,
}

/// Decodes one COBS piece (no `0x00` delimiter) into `out` (replaced).
///
/// Zero bytes inside a run are not looked for: the deframer splits at every zero, so its
/// pieces hold none, and a corrupted piece is caught by the frame's CRC anyway.
pub fn decode_into(src: &[u8], out: &mut Vec<u8>) -> Result<(), CobsFault> {
    // every block of `code` source bytes decodes to at most `code` bytes, so `o <= i` and
    // the decoded frame fits in `src.len()` bytes
    out.clear();
    out.resize(src.len(), 0);
    let dst = out.as_mut_slice();
    let (mut i, mut o) = (0, 0);
    while i < src.len() {
        let code = usize::from(src[i]);
        if code == 0 {
            out.clear();
            return Err(CobsFault::ZeroCode);
        }
        let run_end = i + code;
        if run_end > src.len() {
            out.clear();
            return Err(CobsFault::Overrun);
        }
        let len = code - 1;
        if len <= 16 && i + 17 <= src.len() {
            // a short run (accumulator samples hold many zero bytes) as one fixed 16-byte
            // move, no memcpy call; the bytes past `len` are overwritten by what follows or
            // cut by the final truncate (o + 16 <= i + 16 < src.len() = dst.len())
            dst[o..o + 16].copy_from_slice(&src[i + 1..i + 17]);
        } else {
            dst[o..o + len].copy_from_slice(&src[i + 1..run_end]);
        }
        o += len;
        i = run_end;
        // a code below 0xFF stands for a zero byte too, except after the last run
        if code < 0xFF && i < src.len() {
            dst[o] = 0;
            o += 1;
        }
    }
    out.truncate(o);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn encode(src: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        encode_into(src, &mut out);
        out
    }

    #[test]
    fn known_vectors() {
        // Examples of the COBS paper / Wikipedia table.
        assert_eq!(encode(&[]), [0x01, 0x00]);
        assert_eq!(encode(&[0x00]), [0x01, 0x01, 0x00]);
        assert_eq!(encode(&[0x00, 0x00]), [0x01, 0x01, 0x01, 0x00]);
        assert_eq!(
            encode(&[0x11, 0x22, 0x00, 0x33]),
            [0x03, 0x11, 0x22, 0x02, 0x33, 0x00]
        );
        assert_eq!(
            encode(&[0x11, 0x00, 0x00, 0x00]),
            [0x02, 0x11, 0x01, 0x01, 0x01, 0x00]
        );
        let run: Vec<u8> = (1..=254).collect();
        let enc = encode(&run);
        assert_eq!(enc.len(), 256);
        assert_eq!(enc[0], 0xFF);
        assert_eq!(enc[255], 0x00);
        let mut run255: Vec<u8> = (1..=255).collect();
        let enc = encode(&run255);
        assert_eq!(&enc[..1], &[0xFF]);
        assert_eq!(&enc[255..], &[0x02, 0xFF, 0x00]);
        run255.push(0);
        assert_eq!(&encode(&run255)[255..], &[0x02, 0xFF, 0x01, 0x00]);
    }

    #[test]
    fn round_trip_random_frames() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let mut dec = Vec::new();
        for _ in 0..2000 {
            let n = rng.random_range(0..1200);
            let zero_rate = rng.random_range(0.0..1.0);
            let src: Vec<u8> = (0..n)
                .map(|_| {
                    if rng.random_bool(zero_rate) {
                        0
                    } else {
                        rng.random_range(1..=255)
                    }
                })
                .collect();
            let enc = encode(&src);
            assert!(enc.len() <= max_encoded_len(n) + 1);
            assert_eq!(enc.iter().filter(|&&b| b == 0).count(), 1);
            decode_into(&enc[..enc.len() - 1], &mut dec).unwrap();
            assert_eq!(dec, src);
        }
    }

    #[test]
    fn cut_piece_is_an_overrun_or_a_shorter_frame() {
        let src: Vec<u8> = (0..100u8).map(|k| k.wrapping_mul(37)).collect();
        let enc = encode(&src);
        let mut dec = Vec::new();
        for cut in 1..enc.len() - 1 {
            match decode_into(&enc[..cut], &mut dec) {
                Ok(()) => assert!(dec.len() < src.len()),
                Err(e) => assert_eq!(e, CobsFault::Overrun),
            }
        }
        assert_eq!(
            decode_into(&[2, 7, 0, 1], &mut dec),
            Err(CobsFault::ZeroCode)
        );
    }
}
