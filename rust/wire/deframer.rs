//! Streaming COBS deframer: bytes in any chunking, pieces out at each `0x00`.
//!
//! A piece is the bytes between two delimiters. A piece that grows past the longest encoded
//! frame is reported once as oversize and its bytes are dropped up to the next `0x00`, where
//! the deframer is in step again; so garbage, a lost delimiter or a device that sends no
//! framing at all cost memory bounded by one frame. Empty pieces (`0x00 0x00`) are not frames
//! and are skipped without a count: a writer may send a `0x00` to close a torn frame.

use super::cobs::max_encoded_len;
use super::frame::MAX_FRAME_LEN;

/// Longest encoded frame the deframer accepts (without its delimiter).
pub const MAX_PIECE_LEN: usize = max_encoded_len(MAX_FRAME_LEN);

/// What the deframer hands on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Piece<'a> {
    /// An encoded frame (no `0x00` inside). `at_end`: the stream's unterminated tail.
    Frame { bytes: &'a [u8], at_end: bool },
    /// A piece longer than [`MAX_PIECE_LEN`].
    Oversize,
}

/// State between two chunks: the bytes of the unfinished piece.
#[derive(Debug, Default)]
pub struct Deframer {
    buf: Vec<u8>,
    discarding: bool,
}

impl Deframer {
    pub fn new() -> Self {
        Self::default()
    }

    /// Bytes waiting for their delimiter.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Splits `data` at each `0x00`, handing every finished piece to `sink`.
    pub fn push(&mut self, data: &[u8], mut sink: impl FnMut(Piece<'_>)) {
        let mut rest = data;
        while let Some(z) = memchr::memchr(0, rest) {
            let chunk = &rest[..z];
            rest = &rest[z + 1..];
            if self.discarding {
                self.discarding = false;
            } else if self.buf.is_empty() {
                // the common case: a whole piece inside this chunk, handed on without a copy
                if chunk.len() > MAX_PIECE_LEN {
                    sink(Piece::Oversize);
                } else if !chunk.is_empty() {
                    sink(Piece::Frame {
                        bytes: chunk,
                        at_end: false,
                    });
                }
            } else if self.buf.len() + chunk.len() > MAX_PIECE_LEN {
                sink(Piece::Oversize);
            } else {
                self.buf.extend_from_slice(chunk);
                sink(Piece::Frame {
                    bytes: &self.buf,
                    at_end: false,
                });
            }
            self.buf.clear();
        }
        if self.discarding {
            return;
        }
        if self.buf.len() + rest.len() > MAX_PIECE_LEN {
            sink(Piece::Oversize);
            self.buf.clear();
            self.discarding = true;
        } else {
            self.buf.extend_from_slice(rest);
        }
    }

    /// The stream ended: its unterminated tail, if any, is handed on as the last piece.
    pub fn finish(&mut self, mut sink: impl FnMut(Piece<'_>)) {
        if !self.discarding && !self.buf.is_empty() {
            sink(Piece::Frame {
                bytes: &self.buf,
                at_end: true,
            });
        }
        self.buf.clear();
        self.discarding = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pieces(chunks: &[&[u8]], finish: bool) -> Vec<Result<(Vec<u8>, bool), ()>> {
        let mut d = Deframer::new();
        let mut got = Vec::new();
        let mut sink = |p: Piece<'_>| {
            got.push(match p {
                Piece::Frame { bytes, at_end } => Ok((bytes.to_vec(), at_end)),
                Piece::Oversize => Err(()),
            })
        };
        for c in chunks {
            d.push(c, &mut sink);
        }
        if finish {
            d.finish(&mut sink);
        }
        got
    }

    #[test]
    fn splits_at_zeros_across_any_chunking() {
        let stream = [1u8, 2, 0, 0, 3, 4, 5, 0, 6];
        let whole = pieces(&[&stream], true);
        for cut in 0..=stream.len() {
            let (a, b) = stream.split_at(cut);
            assert_eq!(pieces(&[a, b], true), whole, "cut at {cut}");
        }
        assert_eq!(
            whole,
            vec![
                Ok((vec![1, 2], false)),
                Ok((vec![3, 4, 5], false)),
                Ok((vec![6], true))
            ]
        );
    }

    #[test]
    fn oversize_piece_is_reported_once_and_resynchronises() {
        let junk = vec![7u8; MAX_PIECE_LEN + 10];
        let chunks: Vec<&[u8]> = junk.chunks(1000).collect();
        let mut all = chunks.clone();
        let tail: &[u8] = &[0, 9, 9, 0];
        all.push(tail);
        assert_eq!(pieces(&all, true), vec![Err(()), Ok((vec![9, 9], false))]);
        let mut one = junk.clone();
        one.extend_from_slice(tail);
        assert_eq!(
            pieces(&[&one], true),
            vec![Err(()), Ok((vec![9, 9], false))]
        );
    }
}
