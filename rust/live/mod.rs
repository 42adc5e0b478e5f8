//! The live loop's compiled half (`uwbphase live` on a byte stream: a serial port, a pty, a
//! TCP socket): a reader thread that reads the descriptor, keeps the bytes for the capture
//! log and decodes wire format v1 into a bounded queue ([`reader`]), and the trackers, one
//! [`crate::pipeline::Ranger`] per device id, that the consumer runs on what it takes from
//! the queue ([`trackers`]), writing each estimate to the compiled sinks ([`sinks`]: the track
//! CSV, UDP datagrams) as it comes ([`consumer`]). None of it touches Python: the consumer (the pyo3 seam,
//! `rust/py/live.rs`) waits and tracks with the GIL released and wakes Python once per batch.
//!
//! POSIX only (`poll`, `read` on a file descriptor).

pub mod consumer;
pub mod reader;
pub mod recorder;
pub mod sinks;
pub mod trackers;

pub use consumer::{Consumer, Taken};
pub use reader::{Batch, Link, QueuedCapture, Reader};
pub use recorder::LogRecorder;
pub use sinks::{Format, Layout, NativeSink, Transport};
pub use trackers::Trackers;
