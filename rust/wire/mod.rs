//! Wire format v1 (`docs/wire-format.md`): how a radar's microcontroller sends CIR captures to
//! the host, and how the host decodes them.
//!
//! A frame is `magic "UW" | version 1 | kind | u32 sequence | body | u32 CRC-32C`. On byte
//! streams (serial, TCP, files, the `.uwbcap` capture log) each frame is COBS-encoded and ended
//! by one `0x00`; on datagrams (UDP) one unencoded frame fills one datagram.
//!
//! Pieces, one concept each:
//! - [`crc`]: CRC-32C (Castagnoli) of a frame;
//! - [`cobs`]: consistent-overhead byte stuffing, encode and decode;
//! - [`samples`]: int16 / int24 / float32 sample packing and unpacking to complex64;
//! - [`frame`]: the frame layout of the four kinds, parse and build;
//! - [`time`]: device time unwrapped across the 40-bit rollover;
//! - [`deframer`]: the streaming COBS deframer that resynchronises at the next `0x00`;
//! - [`counters`]: one counter per fault kind;
//! - [`decoder`]: all of the above, bytes in, captures and device events out.

pub mod cobs;
pub mod counters;
pub mod crc;
pub mod decoder;
pub mod deframer;
pub mod frame;
pub mod samples;
pub mod time;

pub use counters::WireCounters;
pub use decoder::{Decoded, Decoder, Event};
pub use frame::{CaptureHeader, FrameKind};
pub use samples::SampleFormat;
