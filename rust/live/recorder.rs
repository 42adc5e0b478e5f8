//! The capture log as the reader thread writes it: every chunk of bytes appended as it is
//! read, before it is decoded, so the log holds every frame whatever happens after (a lagging
//! consumer, a signal, a kill). The rules of `python/uwbphase/io/capture_log.py`'s writer,
//! which opened the file and wrote its first header: before the first bytes after a silence
//! of more than [`SILENCE_MARK_S`], and after a reconnect ([`LogRecorder::mark`]), a log-header
//! frame (kind 4) with the host time; a torn frame in front of a reconnect's mark is closed
//! with a `0x00` first. A write that fails (disk full) stops the log; its errno is kept for
//! the caller to report, and the reading goes on.

use std::os::fd::{AsRawFd, OwnedFd, RawFd};
use std::time::Instant;

use crate::float_text::push_repr;
use crate::wire::{cobs, frame};
use crate::CoreResult;

use super::reader::{duplicate, unix_now_s};

/// A silence this long before new bytes marks the host time in the log, s.
pub const SILENCE_MARK_S: f64 = 1.0;

/// The log's descriptor (a duplicate of the Python writer's, `O_APPEND`) and its state.
#[derive(Debug)]
pub struct LogRecorder {
    fd: OwnedFd,
    /// The header's JSON up to (not including) `,"host_time_unix_s":...}`.
    header_prefix: String,
    at_boundary: bool,
    last_write: Instant,
    /// errno of the write that stopped the log.
    pub failed: Option<i32>,
    frame: Vec<u8>,
    encoded: Vec<u8>,
}

impl LogRecorder {
    /// `at_boundary`: the file ends with a whole frame (it does after the writer's header).
    pub fn new(fd: RawFd, header_prefix: &str, at_boundary: bool) -> CoreResult<Self> {
        Ok(LogRecorder {
            fd: duplicate(fd)?,
            header_prefix: header_prefix.to_string(),
            at_boundary,
            last_write: Instant::now(),
            failed: None,
            frame: Vec::new(),
            encoded: Vec::new(),
        })
    }

    /// Appends stream bytes exactly as they arrived (a silence before them marked first).
    pub fn write(&mut self, data: &[u8]) {
        if data.is_empty() || self.failed.is_some() {
            return;
        }
        let now = Instant::now();
        if now.duration_since(self.last_write).as_secs_f64() > SILENCE_MARK_S && self.at_boundary {
            self.header();
        }
        self.last_write = now;
        self.append(data);
        self.at_boundary = data.last() == Some(&0);
    }

    /// Marks the host time now (after a reconnect); a torn frame is closed first.
    pub fn mark(&mut self) {
        if self.failed.is_some() {
            return;
        }
        if !self.at_boundary {
            self.append(&[0]);
            self.at_boundary = true;
        }
        self.header();
        self.last_write = Instant::now();
    }

    fn header(&mut self) {
        // host_time_unix_s rounded to the microsecond: round(t * 1e6) / 1e6
        let t = (unix_now_s() * 1e6).round() / 1e6;
        let mut json = String::with_capacity(self.header_prefix.len() + 40);
        json.push_str(&self.header_prefix);
        json.push_str(",\"host_time_unix_s\":");
        push_repr(&mut json, t);
        json.push('}');
        self.frame.clear();
        if frame::build_log_header(&mut self.frame, 0, &json).is_err() {
            return; // (the writer checked its header fits; this cannot be longer by more)
        }
        self.encoded.clear();
        cobs::encode_into(&self.frame, &mut self.encoded);
        let encoded = std::mem::take(&mut self.encoded);
        self.append(&encoded);
        self.encoded = encoded;
    }

    fn append(&mut self, mut data: &[u8]) {
        while !data.is_empty() && self.failed.is_none() {
            // SAFETY: `data` is valid for reads of its length.
            let n = unsafe { libc::write(self.fd.as_raw_fd(), data.as_ptr().cast(), data.len()) };
            if n > 0 {
                data = &data[n as usize..];
                continue;
            }
            let errno = std::io::Error::last_os_error().raw_os_error().unwrap_or(0);
            if n < 0 && errno == libc::EINTR {
                continue;
            }
            self.failed = Some(if n == 0 { libc::ENOSPC } else { errno });
        }
    }
}
