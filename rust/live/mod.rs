//! The live loop's compiled half (`uwbphase live` on a byte stream: a serial port, a pty, a
//! TCP socket): a reader thread that reads the descriptor, keeps the bytes for the capture
//! log and decodes wire format v1 into a bounded queue ([`reader`]), and the trackers, one
//! [`crate::pipeline::Ranger`] per device id, that the consumer runs on what it takes from
//! the queue ([`trackers`]). None of it touches Python: the consumer (the pyo3 seam,
//! `rust/py/live.rs`) waits and tracks with the GIL released and wakes Python once per batch.
//!
//! POSIX only (`poll`, `read` on a file descriptor).

pub mod reader;
pub mod trackers;

pub use reader::{Batch, Link, QueuedCapture, Reader};
pub use trackers::Trackers;
