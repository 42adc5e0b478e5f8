//! The reader thread over a pipe: captures in order with their fields, every byte kept,
//! the oldest dropped and counted beyond the bound, the end of the stream a lost link that a
//! new descriptor continues (one decoder: counters go on), garbage counted, never a panic.

use super::*;
use crate::wire::cobs;
use crate::wire::frame::{build_capture, CaptureHeader};
use crate::wire::samples::SampleFormat;

fn frame(seq: u32, device_id: u8, channel: u8, rx_timestamp: u64) -> Vec<u8> {
    let cir: Vec<Complex32> = (0..8)
        .map(|k| Complex32::new(k as f32, -(k as f32)))
        .collect();
    let header = CaptureHeader {
        device_id,
        channel,
        format: SampleFormat::Int16,
        flags: 2,
        rx_timestamp,
        first_path_index: 3 << 6,
        window_start: 7,
        n_samples: 8,
        preamble_symbols: 64,
    };
    let (mut raw, mut enc) = (Vec::new(), Vec::new());
    build_capture(&mut raw, seq, &header, &cir).unwrap();
    cobs::encode_into(&raw, &mut enc);
    enc
}

struct Pipe {
    read: OwnedFd,
    write: Option<OwnedFd>,
}

fn pipe() -> Pipe {
    let mut fds = [0; 2];
    // SAFETY: `fds` has room for the two descriptors.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    // SAFETY: both just made, owned here.
    unsafe {
        Pipe {
            read: OwnedFd::from_raw_fd(fds[0]),
            write: Some(OwnedFd::from_raw_fd(fds[1])),
        }
    }
}

impl Pipe {
    fn send(&self, bytes: &[u8]) {
        let fd = self.write.as_ref().unwrap().as_raw_fd();
        // SAFETY: `bytes` valid for reads of its length.
        let n = unsafe { libc::write(fd, bytes.as_ptr().cast(), bytes.len()) };
        assert_eq!(n as usize, bytes.len());
    }
}

/// Takes until `n` captures came (or 5 s passed).
fn take_n(reader: &Reader, n: usize) -> (Vec<QueuedCapture>, Vec<u8>) {
    let (mut got, mut bytes) = (Vec::new(), Vec::new());
    let deadline = Instant::now() + Duration::from_secs(5);
    while got.len() < n && Instant::now() < deadline {
        let b = reader.take(Duration::from_millis(100));
        got.extend(b.captures);
        bytes.extend(b.bytes);
    }
    (got, bytes)
}

#[test]
fn captures_arrive_in_order_with_their_fields_and_every_byte_is_kept() {
    let p = pipe();
    let reader = Reader::new(16, true);
    reader.attach(p.read.as_raw_fd()).unwrap();
    let (mut sent, start) = (Vec::new(), unix_now_s());
    for seq in 0..5u32 {
        let f = frame(seq, 3, [5, 9][seq as usize % 2], 1000 * u64::from(seq));
        // (a frame in two writes: its first half must not wake the consumer with nothing)
        p.send(&f[..4]);
        std::thread::sleep(Duration::from_millis(2));
        p.send(&f[4..]);
        sent.extend(f);
    }
    let (got, mut bytes) = take_n(&reader, 5);
    let after = unix_now_s();
    reader.stop();
    bytes.extend(reader.take(Duration::ZERO).bytes);
    assert_eq!(got.len(), 5);
    assert_eq!(bytes, sent);
    for (k, c) in got.iter().enumerate() {
        assert_eq!(c.seq, k as u32);
        assert_eq!((c.device_id, c.channel, c.flags), (3, [5, 9][k % 2], 2));
        assert_eq!(
            (c.window_start, c.preamble_symbols, c.sample_format),
            (7, 64, 1)
        );
        assert_eq!(c.cir.len(), 8);
        assert_eq!(c.cir[2], Complex32::new(2.0, -2.0));
        assert!(start <= c.arrival_s && c.arrival_s <= after);
    }
    assert!(got.windows(2).all(|w| w[1].t_s > w[0].t_s));
    assert_eq!(reader.counters().captures, 5);
    assert_eq!(reader.link(), Link::Stopped);
}

#[test]
fn a_full_queue_drops_its_oldest_and_counts_them_but_keeps_every_byte() {
    let p = pipe();
    let reader = Reader::new(3, true);
    reader.attach(p.read.as_raw_fd()).unwrap();
    let mut sent = Vec::new();
    for seq in 0..10u32 {
        sent.extend(frame(seq, 0, 5, 1000 * u64::from(seq)));
    }
    p.send(&sent);
    let deadline = Instant::now() + Duration::from_secs(5);
    while reader.counters().captures < 10 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    let b = reader.take(Duration::from_millis(100));
    let seqs: Vec<u32> = b.captures.iter().map(|c| c.seq).collect();
    assert_eq!(seqs, [7, 8, 9]);
    assert_eq!(reader.dropped(), 7);
    assert_eq!(b.bytes, sent);
    assert_eq!(reader.queue_len(), 0);
}

#[test]
fn the_end_of_the_stream_is_a_lost_link_and_a_new_descriptor_goes_on() {
    let mut p = pipe();
    let reader = Reader::new(16, false);
    reader.attach(p.read.as_raw_fd()).unwrap();
    assert!(reader.attach(p.read.as_raw_fd()).is_err()); // (one descriptor at a time)
    let mut torn = frame(0, 0, 5, 0);
    torn.extend(&frame(1, 0, 9, 1000)[..10]); // (the second frame cut by the unplug)
    p.send(&torn);
    p.write = None; // (the writer closes: end of file, hang-up)
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut got = Vec::new();
    let mut link = Link::Open;
    while link == Link::Open && Instant::now() < deadline {
        let b = reader.take(Duration::from_millis(100));
        got.extend(b.captures);
        link = b.link;
        assert!(b.bytes.is_empty()); // (not kept)
    }
    assert_eq!(link, Link::Lost);
    assert_eq!(got.len(), 1);
    assert_eq!(reader.counters().truncated, 1);
    // (a lost link does not make a take wait)
    let t0 = Instant::now();
    assert_eq!(reader.take(Duration::from_secs(2)).link, Link::Lost);
    assert!(t0.elapsed() < Duration::from_secs(1));
    let q = pipe();
    reader.attach(q.read.as_raw_fd()).unwrap();
    q.send(&frame(2, 0, 5, 2000));
    let (more, _) = take_n(&reader, 1);
    assert_eq!(more.len(), 1);
    assert_eq!(more[0].seq, 2);
    assert_eq!(reader.counters().captures, 2); // (the same decoder)
    assert_eq!(reader.counters().frames_missing, 1); // (the torn frame)
    drop(reader); // (stops its thread)
}

#[test]
fn garbage_is_counted_and_never_stops_the_reader() {
    let p = pipe();
    let reader = Reader::new(16, false);
    reader.attach(p.read.as_raw_fd()).unwrap();
    let mut state = 0x1234_5678u32;
    let mut junk = Vec::new();
    for _ in 0..20_000 {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        junk.push((state & 0xFF) as u8);
    }
    junk.push(0);
    p.send(&junk);
    p.send(&frame(0, 0, 5, 0));
    let (got, _) = take_n(&reader, 1);
    assert_eq!(got.len(), 1);
    let c = reader.counters();
    assert!(c.faults() > 0);
    assert_eq!(reader.link(), Link::Open);
}

#[test]
fn a_bad_descriptor_is_an_error_not_a_panic() {
    let reader = Reader::new(0, false);
    assert!(reader.attach(-1).is_err());
    assert!(reader.attach(1 << 20).is_err());
    assert_eq!(reader.link(), Link::Stopped);
    assert!(reader.take(Duration::from_millis(1)).captures.is_empty());
}

/// Everything waiting in the pipe's read end (the writer closed).
fn drain(fd: &OwnedFd) -> Vec<u8> {
    let (mut all, mut buf) = (Vec::new(), [0u8; 4096]);
    loop {
        // SAFETY: `buf` valid for writes of its length.
        let n = unsafe { libc::read(fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
        if n <= 0 {
            return all;
        }
        all.extend_from_slice(&buf[..n as usize]);
    }
}

#[test]
fn the_log_gets_every_byte_as_read_and_a_mark_closes_a_torn_frame() {
    let (p, log) = (pipe(), pipe());
    let reader = Reader::new(1, false); // (a queue of one: the log keeps all the same)
    let prefix = r#"{"source":"test""#;
    let log_fd = log.write.as_ref().unwrap().as_raw_fd();
    reader.record_to(LogRecorder::new(log_fd, prefix, true).unwrap());
    reader.attach(p.read.as_raw_fd()).unwrap();
    let mut sent = Vec::new();
    for seq in 0..4u32 {
        sent.extend(frame(seq, 0, 5, 1000 * u64::from(seq)));
    }
    let torn = &frame(4, 0, 9, 4000)[..9];
    p.send(&sent);
    p.send(torn);
    let deadline = Instant::now() + Duration::from_secs(5);
    while reader.counters().bytes < (sent.len() + torn.len()) as u64 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    reader.stop();
    reader.mark_log();
    assert_eq!(reader.record_error(), None);
    reader.stop_recording();
    let mut log = log;
    log.write = None;
    let written = drain(&log.read);
    let mut want = sent.clone();
    want.extend_from_slice(torn);
    assert!(written.starts_with(&want));
    // then the torn frame closed, and one log-header frame with the host time
    let rest = &written[want.len()..];
    assert_eq!(rest[0], 0);
    let mut dec = Decoder::new();
    let mut out = Decoded::default();
    dec.feed(&rest[1..], f64::NAN, &mut out);
    assert_eq!(dec.counters().log_headers, 1);
    let Event::LogHeader { json } = &out.events[0] else {
        panic!("expected a log header, got {:?}", out.events);
    };
    assert!(json.starts_with(prefix) && json.contains(r#","host_time_unix_s":"#));
    assert!(reader.take(Duration::ZERO).captures.len() <= 1);
}

#[test]
fn the_consumer_tracks_writes_its_sinks_at_once_and_gathers_a_batch() {
    use crate::live::{Consumer, Format, Layout, NativeSink, Trackers, Transport};
    use crate::pipeline::{RangerParams, Stages};
    use crate::testing::rover_ranger;

    let (p, out) = (pipe(), pipe());
    let reader = Reader::new(64, false);
    reader.attach(p.read.as_raw_fd()).unwrap();
    let template = rover_ranger(Stages::ABCD, RangerParams::defaults(2), 0);
    let mut consumer = Consumer::new(Trackers::new(template));
    let columns = vec!["t_s".to_string(), "device_id".to_string()];
    let layout = Layout::new(Format::CsvRow, &columns).unwrap();
    let out_fd = out.write.as_ref().unwrap().as_raw_fd();
    consumer
        .sinks
        .push(NativeSink::new(out_fd, layout, Transport::Write, true).unwrap());
    let frames: Vec<Vec<u8>> = (0..5u32)
        .map(|seq| frame(seq, [0, 4][seq as usize % 2], 5, 1000 * u64::from(seq)))
        .collect();
    let writer = std::thread::spawn(move || {
        for f in frames {
            p.send(&f);
            std::thread::sleep(Duration::from_millis(20));
        }
        p // (kept open until all is sent)
    });
    let taken = consumer.take(&reader, Duration::from_secs(5), Duration::from_millis(500));
    let _p = writer.join().unwrap();
    assert_eq!(taken.captures.len(), 5); // (one take: gathered for 0.5 s after the first)
    assert!(taken.outputs.iter().all(Option::is_some));
    for (c, &sent) in taken.captures.iter().zip(&taken.sent_s) {
        assert!(sent >= c.arrival_s, "left the sinks after it arrived");
    }
    assert_eq!(consumer.trackers.devices(), vec![0, 4]);
    consumer.sinks.clear();
    let mut out = out;
    out.write = None;
    let text = String::from_utf8(drain(&out.read)).unwrap();
    assert_eq!(text.lines().count(), 5);
    assert!(text.lines().all(|l| l.ends_with(",0") || l.ends_with(",4")));
    // without gathering, a take returns what is there
    let t0 = Instant::now();
    let empty = consumer.take(&reader, Duration::from_millis(50), Duration::ZERO);
    assert!(empty.captures.is_empty() && t0.elapsed() < Duration::from_secs(2));
}
