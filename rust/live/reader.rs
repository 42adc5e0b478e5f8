//! The reader thread: a byte stream's file descriptor in, decoded captures out, into a
//! bounded queue that a consumer takes in batches.
//!
//! Per wake-up: one `poll` (at most [`POLL_INTERVAL_MS`], so that a stop is seen), one `read`
//! of everything waiting (up to [`READ_BLOCK_BYTES`]), the host time of that read as the
//! captures' arrival time, the bytes appended to the capture log ([`super::recorder`]; never
//! dropped: the log holds every frame however far the consumer falls behind) and, if asked,
//! kept for the consumer, the frames decoded, the captures queued. When more than `queue_size` captures wait, the oldest are dropped and counted: a
//! late estimate is worth less than a fresh one. The consumer is woken by a condition
//! variable, for captures and device events only (not for the bytes of a frame's start).
//!
//! The link ends when the descriptor says so (end of file, `EIO` of an unplugged USB port or
//! a pty whose master closed, a hang-up): the thread decodes or counts the torn tail, hands
//! the decoder back (its counters and device clocks go on over the next link) and ends; the
//! consumer sees [`Link::Lost`] and may [`Reader::attach`] a reopened descriptor.

use std::collections::VecDeque;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use super::recorder::LogRecorder;
use crate::wire::{Decoded, Decoder, Event, WireCounters};
use crate::{Complex32, CoreError, CoreResult};

/// The most one read takes: ~0.7 s of a 921600-baud link, so that a backlog drains in one.
pub const READ_BLOCK_BYTES: usize = 1 << 16;
/// The longest wait in `poll`: how soon a stop is seen, ms.
pub const POLL_INTERVAL_MS: i32 = 50;

/// One decoded capture as the queue holds it (the fields of `uwbphase.sources.Capture`).
#[derive(Debug, Clone, PartialEq)]
pub struct QueuedCapture {
    pub device_id: u8,
    pub channel: u8,
    /// Device time unwrapped, seconds from the device's first capture.
    pub t_s: f64,
    /// First-path index relative to `cir[0]`, samples (NaN: not reported).
    pub fp_index: f64,
    pub cir: Vec<Complex32>,
    /// Host time (Unix seconds) the read that completed the frame returned.
    pub arrival_s: f64,
    pub seq: u32,
    pub rx_timestamp: u64,
    pub flags: u8,
    pub sample_format: u8,
    pub window_start: u16,
    pub preamble_symbols: u16,
}

impl QueuedCapture {
    /// Capture `k` of `out` (no panic on a malformed `out`: missing samples are empty).
    fn of(out: &Decoded, k: usize) -> Self {
        let start = out.offsets[k];
        let cir = out
            .samples
            .get(start..start + usize::from(out.n_samples[k]))
            .unwrap_or(&[])
            .to_vec();
        QueuedCapture {
            device_id: out.device_id[k],
            channel: out.channel[k],
            t_s: out.t_s[k],
            fp_index: out.fp_index[k],
            cir,
            arrival_s: out.arrival_s[k],
            seq: out.seq[k],
            rx_timestamp: out.rx_timestamp[k],
            flags: out.flags[k],
            sample_format: out.format[k],
            window_start: out.window_start[k],
            preamble_symbols: out.preamble_symbols[k],
        }
    }
}

/// Where the link stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// A thread reads a descriptor.
    Open,
    /// The descriptor ended (the device went away); attach a new one to go on.
    Lost,
    /// No thread: never attached, or stopped.
    Stopped,
}

/// What one take moved out of the reader.
#[derive(Debug)]
pub struct Batch {
    /// Oldest first.
    pub captures: Vec<QueuedCapture>,
    pub events: Vec<Event>,
    /// The stream's bytes since the last take (only when the reader keeps them).
    pub bytes: Vec<u8>,
    /// The link after these: [`Link::Lost`] comes after every capture of the lost link.
    pub link: Link,
}

#[derive(Debug)]
struct State {
    queue: VecDeque<QueuedCapture>,
    events: Vec<Event>,
    bytes: Vec<u8>,
    dropped: u64,
    counters: WireCounters,
    link: Link,
    /// The decoder while no thread holds it.
    decoder: Option<Decoder>,
}

#[derive(Debug)]
struct Shared {
    state: Mutex<State>,
    ready: Condvar,
    queue_size: usize,
    keep_bytes: bool,
    /// The capture log, written by the thread as the bytes are read (its own lock: the
    /// consumer never waits for a write).
    recorder: Mutex<Option<LogRecorder>>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // (a panicked holder cannot leave the state torn: every update is a few assignments)
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn recorder(&self) -> MutexGuard<'_, Option<LogRecorder>> {
        self.recorder.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Queues what one read decoded (and its bytes), dropping the oldest beyond the bound.
    fn push(&self, bytes: &[u8], out: &mut Decoded, counters: WireCounters) {
        let fresh: Vec<QueuedCapture> = (0..out.len()).map(|k| QueuedCapture::of(out, k)).collect();
        let wake = !fresh.is_empty() || !out.events.is_empty();
        let mut s = self.lock();
        if self.keep_bytes {
            s.bytes.extend_from_slice(bytes);
        }
        s.queue.extend(fresh);
        let excess = s.queue.len().saturating_sub(self.queue_size);
        s.queue.drain(..excess);
        s.dropped += excess as u64;
        s.events.append(&mut out.events);
        s.counters = counters;
        drop(s);
        out.clear();
        if wake {
            self.ready.notify_one();
        }
    }

    /// The thread's end: the decoder back, the link's new state, the consumer woken.
    fn end(&self, out: &mut Decoded, decoder: Decoder, link: Link) {
        self.push(&[], out, decoder.counters());
        let mut s = self.lock();
        s.decoder = Some(decoder);
        s.link = link;
        drop(s);
        self.ready.notify_one();
    }
}

/// A reader thread's handle: attach a descriptor, take batches, stop. Every method takes
/// `&self`: one thread may stop the reader while another waits in [`Reader::take`].
#[derive(Debug)]
pub struct Reader {
    shared: Arc<Shared>,
    /// The running thread and its stop flag.
    thread: Mutex<Option<(JoinHandle<()>, Arc<AtomicBool>)>>,
}

impl Reader {
    /// At most `queue_size` (>= 1) captures wait; `keep_bytes`: keep the stream's bytes for
    /// the consumer (a capture log).
    pub fn new(queue_size: usize, keep_bytes: bool) -> Self {
        let state = State {
            queue: VecDeque::new(),
            events: Vec::new(),
            bytes: Vec::new(),
            dropped: 0,
            counters: WireCounters::default(),
            link: Link::Stopped,
            decoder: Some(Decoder::new()),
        };
        Reader {
            shared: Arc::new(Shared {
                state: Mutex::new(state),
                ready: Condvar::new(),
                queue_size: queue_size.max(1),
                keep_bytes,
                recorder: Mutex::new(None),
            }),
            thread: Mutex::new(None),
        }
    }

    /// Starts a thread reading `fd` (a duplicate of it: the caller keeps and closes its own).
    /// The decoder goes on from the previous link (counters, sequence numbers, clocks).
    pub fn attach(&self, fd: RawFd) -> CoreResult<()> {
        let mut thread = self.thread.lock().unwrap_or_else(|e| e.into_inner());
        if self.link() == Link::Open {
            return Err(CoreError::InvalidState(
                "live reader: already reading a descriptor".into(),
            ));
        }
        if let Some((handle, _)) = thread.take() {
            let _ = handle.join(); // (ended by itself: the link is lost or stopped)
        }
        let fd = duplicate(fd)?;
        let eof_on_zero = is_socket(&fd);
        let decoder = {
            let mut s = self.shared.lock();
            s.link = Link::Open;
            s.decoder.take().unwrap_or_default()
        };
        let (shared, stop) = (Arc::clone(&self.shared), Arc::new(AtomicBool::new(false)));
        let flag = Arc::clone(&stop);
        let spawned = std::thread::Builder::new()
            .name("uwbphase-reader".into())
            .spawn(move || run(fd, eof_on_zero, decoder, &shared, &flag));
        match spawned {
            Ok(handle) => {
                *thread = Some((handle, stop));
                Ok(())
            }
            Err(e) => {
                let mut s = self.shared.lock();
                s.link = Link::Stopped;
                s.decoder = Some(Decoder::new());
                Err(CoreError::InvalidState(format!(
                    "live reader: no thread: {e}"
                )))
            }
        }
    }

    /// From now on the thread appends every byte it reads to `recorder`, before decoding.
    pub fn record_to(&self, recorder: LogRecorder) {
        *self.shared.recorder() = Some(recorder);
    }

    /// Marks the host time in the capture log (after a reconnect).
    pub fn mark_log(&self) {
        if let Some(r) = self.shared.recorder().as_mut() {
            r.mark();
        }
    }

    /// The errno of the write that stopped the capture log, if one did.
    pub fn record_error(&self) -> Option<i32> {
        self.shared.recorder().as_ref().and_then(|r| r.failed)
    }

    /// Closes the capture log's descriptor (the caller closes its own).
    pub fn stop_recording(&self) {
        *self.shared.recorder() = None;
    }

    /// Every queued capture and event (oldest first) and the kept bytes, waiting up to
    /// `timeout` for a capture or an event while the link is open.
    pub fn take(&self, timeout: Duration) -> Batch {
        let shared = &self.shared;
        let deadline = Instant::now().checked_add(timeout);
        let mut s = shared.lock();
        while s.queue.is_empty() && s.events.is_empty() && s.link == Link::Open {
            let now = Instant::now();
            let left = match deadline {
                Some(d) if d > now => d - now,
                Some(_) => break,
                None => Duration::from_secs(3600),
            };
            s = match shared.ready.wait_timeout(s, left) {
                Ok((guard, _)) => guard,
                Err(poisoned) => poisoned.into_inner().0,
            };
        }
        Batch {
            captures: s.queue.drain(..).collect(),
            events: std::mem::take(&mut s.events),
            bytes: std::mem::take(&mut s.bytes),
            link: s.link,
        }
    }

    /// Stops the thread (within [`POLL_INTERVAL_MS`]); what it queued stays to be taken.
    pub fn stop(&self) {
        let running = self.thread.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some((handle, stop)) = running {
            stop.store(true, Ordering::Relaxed);
            let _ = handle.join(); // (a panic is not propagated: the link is then stopped)
        }
        let mut s = self.shared.lock();
        if s.link == Link::Open {
            s.link = Link::Stopped; // (a thread that panicked: never set by `end`)
        }
        drop(s);
        self.shared.ready.notify_all(); // (a take waiting in another thread returns)
    }

    pub fn link(&self) -> Link {
        self.shared.lock().link
    }

    /// The decoder's counters as of its latest read.
    pub fn counters(&self) -> WireCounters {
        self.shared.lock().counters
    }

    /// Captures dropped because the queue was full, since the start.
    pub fn dropped(&self) -> u64 {
        self.shared.lock().dropped
    }

    /// Captures queued now.
    pub fn queue_len(&self) -> usize {
        self.shared.lock().queue.len()
    }
}

impl Drop for Reader {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The thread: read, decode, queue, until stopped or the link ends.
fn run(fd: OwnedFd, eof_on_zero: bool, mut decoder: Decoder, shared: &Shared, stop: &AtomicBool) {
    let mut buf = vec![0u8; READ_BLOCK_BYTES];
    let mut out = Decoded::default();
    let mut lost = false;
    while !stop.load(Ordering::Relaxed) {
        match read_some(fd.as_raw_fd(), &mut buf, eof_on_zero) {
            Read::Data(n) => {
                let (data, arrival_s) = (&buf[..n], unix_now_s());
                if let Some(r) = shared.recorder().as_mut() {
                    r.write(data); // (first: the log gets the bytes whatever comes next)
                }
                decoder.feed(data, arrival_s, &mut out);
                shared.push(data, &mut out, decoder.counters());
            }
            Read::Nothing => {}
            Read::Ended => {
                lost = true;
                break;
            }
        }
    }
    if lost {
        decoder.finish(&mut out); // (the torn frame of the broken link: decoded or counted)
    }
    shared.end(
        &mut out,
        decoder,
        if lost { Link::Lost } else { Link::Stopped },
    );
}

enum Read {
    Data(usize),
    Nothing,
    Ended,
}

/// One `poll` (up to [`POLL_INTERVAL_MS`]) and one `read` of what waits. A zero-byte read is
/// the end of a socket, but on a tty (raw mode, `VMIN` 0) only with a hang-up.
fn read_some(fd: RawFd, buf: &mut [u8], eof_on_zero: bool) -> Read {
    let mut p = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd for the duration of the call.
    let ready = unsafe { libc::poll(&mut p, 1, POLL_INTERVAL_MS) };
    if ready < 0 {
        return if errno() == libc::EINTR {
            Read::Nothing
        } else {
            Read::Ended
        };
    }
    if ready == 0 {
        return Read::Nothing;
    }
    if p.revents & libc::POLLNVAL != 0 {
        return Read::Ended;
    }
    let hung_up = p.revents & (libc::POLLHUP | libc::POLLERR) != 0;
    // SAFETY: `buf` is valid for writes of `buf.len()` bytes.
    let n = unsafe { libc::read(fd, buf.as_mut_ptr().cast(), buf.len()) };
    if n > 0 {
        return Read::Data(n as usize);
    }
    let again = n < 0 && matches!(errno(), libc::EAGAIN | libc::EINTR);
    if (n == 0 && (eof_on_zero || hung_up)) || (n < 0 && !again) || (again && hung_up) {
        Read::Ended // (EIO: a USB port unplugged, a pty's master closed)
    } else {
        Read::Nothing
    }
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

/// A close-on-exec duplicate of `fd`, owned by the reader.
pub(super) fn duplicate(fd: RawFd) -> CoreResult<OwnedFd> {
    if fd < 0 {
        return Err(CoreError::invalid("fd", "an open file descriptor", fd));
    }
    // SAFETY: fcntl on any integer is safe; it fails with EBADF on a closed descriptor.
    let new = unsafe { libc::fcntl(fd, libc::F_DUPFD_CLOEXEC, 0) };
    if new < 0 {
        let e = std::io::Error::last_os_error();
        return Err(CoreError::invalid(
            "fd",
            "an open file descriptor",
            format!("{fd} ({e})"),
        ));
    }
    // SAFETY: `new` is a descriptor just made and owned by no one else.
    Ok(unsafe { OwnedFd::from_raw_fd(new) })
}

fn is_socket(fd: &OwnedFd) -> bool {
    // SAFETY: `st` is written by fstat before it is read; zeroed is a valid `stat`.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    let ok = unsafe { libc::fstat(fd.as_raw_fd(), &mut st) } == 0;
    ok && (st.st_mode & libc::S_IFMT) == libc::S_IFSOCK
}

pub(super) fn unix_now_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(f64::NAN, |d| d.as_secs_f64())
}

#[cfg(test)]
mod tests;
