//! Property tests of the decoder (seeded generators, so failures reproduce): encode then
//! decode is the identity; any byte string decodes without panic to exactly the intact frames
//! it contains; faults are counted one per faulty frame.

use super::*;
use crate::wire::frame::{build_capture, build_hello, build_status, CaptureHeader};
use crate::wire::samples::SampleFormat;
use crate::wire::time::TICK_S;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

struct Sent {
    header: CaptureHeader,
    seq: u32,
    cir: Vec<Complex32>,
}

fn random_capture(rng: &mut Xoshiro256PlusPlus, seq: u32, t_ticks: u64) -> Sent {
    let format = [
        SampleFormat::Int16,
        SampleFormat::Int24,
        SampleFormat::Float32,
    ][rng.random_range(0..3)];
    let n = rng.random_range(0..120u16);
    let cir = (0..n)
        .map(|_| {
            let mut v = || match format {
                SampleFormat::Int16 => f32::from(rng.random::<i16>()),
                SampleFormat::Int24 => rng.random_range(-(1 << 23)..(1 << 23)) as f32,
                SampleFormat::Float32 => f32::from_bits(rng.random::<u32>() & 0xBFFF_FFFF),
            };
            Complex32::new(v(), v())
        })
        .collect();
    let header = CaptureHeader {
        device_id: 0,
        channel: [5, 9][rng.random_range(0..2)],
        format,
        flags: rng.random_range(0..4),
        rx_timestamp: t_ticks & frame::RX_TIMESTAMP_MASK,
        first_path_index: rng.random(),
        window_start: rng.random(),
        n_samples: n,
        preamble_symbols: rng.random(),
    };
    Sent { header, seq, cir }
}

fn encoded(s: &Sent) -> Vec<u8> {
    let mut raw = Vec::new();
    build_capture(&mut raw, s.seq, &s.header, &s.cir).unwrap();
    let mut enc = Vec::new();
    cobs::encode_into(&raw, &mut enc);
    enc
}

fn same_bits(a: &[Complex32], b: &[Complex32]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.re.to_bits() == y.re.to_bits() && x.im.to_bits() == y.im.to_bits())
}

fn check_received(out: &Decoded, sent: &[&Sent]) {
    assert_eq!(out.len(), sent.len());
    for (k, s) in sent.iter().enumerate() {
        assert_eq!(out.seq[k], s.seq);
        assert_eq!(out.channel[k], s.header.channel);
        assert_eq!(out.rx_timestamp[k], s.header.rx_timestamp);
        assert_eq!(out.window_start[k], s.header.window_start);
        assert_eq!(out.flags[k], s.header.flags);
        let fp = s.header.fp_index();
        assert!(out.fp_index[k] == fp || (fp.is_nan() && out.fp_index[k].is_nan()));
        assert!(same_bits(out.cir(k), &s.cir), "capture {k}");
    }
}

fn feed_in_random_chunks(
    dec: &mut Decoder,
    rng: &mut Xoshiro256PlusPlus,
    stream: &[u8],
) -> Decoded {
    let mut out = Decoded::default();
    let mut at = 0;
    while at < stream.len() {
        let n = rng.random_range(1..700).min(stream.len() - at);
        dec.feed(&stream[at..at + n], f64::NAN, &mut out);
        at += n;
    }
    dec.finish(&mut out);
    out
}

#[test]
fn encode_then_decode_is_the_identity() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    for round in 0..20 {
        let base = rng.random::<u64>();
        let sent: Vec<Sent> = (0..50u32)
            .map(|k| {
                random_capture(
                    &mut rng,
                    k.wrapping_add(round * 1000),
                    base + u64::from(k) * 511_000_000,
                )
            })
            .collect();
        let stream: Vec<u8> = sent.iter().flat_map(encoded).collect();
        let mut dec = Decoder::new();
        let out = feed_in_random_chunks(&mut dec, &mut rng, &stream);
        check_received(&out, &sent.iter().collect::<Vec<_>>());
        assert_eq!(dec.counters().faults(), 0);
        assert_eq!(dec.counters().seq_gaps, 0);
        // 511e6 ticks apart = 8.0 ms, unwrapped across the 40-bit rollover
        for (k, t) in out.t_s.iter().enumerate() {
            assert!((t - k as f64 * 511e6 * TICK_S).abs() < 1e-9);
        }
    }
}

#[test]
fn any_byte_string_decodes_to_exactly_the_intact_frames_in_it() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    for _ in 0..40 {
        let mut stream = Vec::new();
        let mut sent = Vec::new();
        let mut seq = 0u32;
        for _ in 0..30 {
            if rng.random_bool(0.5) {
                let s = random_capture(&mut rng, seq, u64::from(seq) * 1000);
                seq += 1;
                stream.extend(encoded(&s));
                sent.push(s);
            } else {
                // garbage of any content, then a delimiter so the next frame starts in step
                let n = rng.random_range(0..400);
                stream.extend((0..n).map(|_| rng.random::<u8>()));
                stream.push(0);
            }
        }
        let mut dec = Decoder::new();
        let out = feed_in_random_chunks(&mut dec, &mut rng, &stream);
        check_received(&out, &sent.iter().collect::<Vec<_>>());
    }
    // pure noise: no panic, no frame
    for _ in 0..200 {
        let n = rng.random_range(0..20_000);
        let noise: Vec<u8> = (0..n).map(|_| rng.random::<u8>()).collect();
        let mut dec = Decoder::new();
        let out = feed_in_random_chunks(&mut dec, &mut rng, &noise);
        assert!(out.is_empty());
        let mut out = Decoded::default();
        dec.feed_datagram(&noise, 0.0, &mut out);
        assert!(out.is_empty());
    }
}

#[test]
fn each_faulty_frame_is_counted_once_and_the_rest_recovered() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let sent: Vec<Sent> = (0..3000u32)
        .map(|k| random_capture(&mut rng, k, u64::from(k) * 511_000_000))
        .collect();
    let mut stream = Vec::new();
    let mut intact = Vec::new();
    let mut faulty = 0;
    for s in &sent {
        let mut enc = encoded(s);
        let body = enc.len() - 1; // keep the delimiter
        match rng.random_range(0..100) {
            0 => {
                // a bit flip that leaves no 0x00 behind
                let at = rng.random_range(0..body);
                let bit = (0..8).map(|b| 1u8 << b).find(|m| enc[at] ^ m != 0).unwrap();
                enc[at] ^= bit;
                faulty += 1;
            }
            1 => {
                enc.remove(rng.random_range(0..body));
                faulty += 1;
            }
            2 => {
                let cut = rng.random_range(1..body);
                enc.drain(cut..body);
                faulty += 1;
            }
            _ => intact.push(s),
        }
        stream.extend(enc);
    }
    let mut dec = Decoder::new();
    let out = feed_in_random_chunks(&mut dec, &mut rng, &stream);
    check_received(&out, &intact);
    let c = dec.counters();
    assert_eq!(c.faults(), faulty);
    assert_eq!(c.frames_missing, faulty);
}

#[test]
fn sequence_duplicates_late_frames_and_restarts() {
    let mut frames = Vec::new();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
    for seq in [0u32, 1, 1, 2, 5, 4, 6, 3_000_000, 3_000_001] {
        frames.extend(encoded(&random_capture(&mut rng, seq, u64::from(seq))));
    }
    let mut dec = Decoder::new();
    let mut out = Decoded::default();
    dec.feed(&frames, f64::NAN, &mut out);
    assert_eq!(out.seq, [0, 1, 2, 5, 6, 3_000_000, 3_000_001]);
    let c = dec.counters();
    assert_eq!((c.duplicates, c.reordered), (1, 1));
    assert_eq!((c.seq_gaps, c.frames_missing), (2, 2 + 2_999_993));
    // far back: a restart, accepted
    let mut again = Vec::new();
    again.extend(encoded(&random_capture(&mut rng, 0, 0)));
    dec.feed(&again, f64::NAN, &mut out);
    assert_eq!(dec.counters().restarts, 1);
    assert_eq!(*out.seq.last().unwrap(), 0);
}

#[test]
fn hello_status_version_and_log_header_events() {
    let mut raw = Vec::new();
    let mut stream = Vec::new();
    build_hello(&mut raw, 0, 0, 0xDECA_0302, "fw 1.0").unwrap();
    cobs::encode_into(&raw, &mut stream);
    raw.clear();
    build_status(&mut raw, 1, 0, [100, 2, 1]);
    cobs::encode_into(&raw, &mut stream);
    // a version-2 frame (CRC made to match): counted and announced once
    for _ in 0..2 {
        raw.clear();
        build_status(&mut raw, 2, 0, [0, 0, 0]);
        raw[2] = 2;
        let end = raw.len() - 4;
        let crc = crate::wire::crc::crc32c(&raw[..end]);
        raw[end..].copy_from_slice(&crc.to_le_bytes());
        cobs::encode_into(&raw, &mut stream);
    }
    raw.clear();
    frame::build_log_header(&mut raw, 0, r#"{"host_time_unix_s": 1.5e9, "source": "x"}"#).unwrap();
    cobs::encode_into(&raw, &mut stream);
    let mut dec = Decoder::new();
    let mut out = Decoded::default();
    dec.feed(&stream, f64::NAN, &mut out);
    assert_eq!(out.events.len(), 4);
    assert!(
        matches!(&out.events[0], Event::Hello { chip_id: 0xDECA_0302, firmware, .. } if firmware == "fw 1.0")
    );
    assert!(matches!(
        out.events[1],
        Event::Status {
            captures_dropped: 2,
            rx_errors: 1,
            ..
        }
    ));
    assert_eq!(out.events[2], Event::Version { version: 2 });
    assert!(matches!(out.events[3], Event::LogHeader { .. }));
    assert_eq!(dec.counters().version, 2);
    assert_eq!(dec.state.marked_host_s, 1.5e9);
    assert_eq!(json_number(r#"{"a":-2.5e-3}"#, "a"), Some(-2.5e-3));
    assert_eq!(json_number(r#"{"a":"x"}"#, "a"), None);
}

#[test]
fn torn_tail_is_one_truncated_frame_and_an_unterminated_intact_frame_is_kept() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let a = random_capture(&mut rng, 0, 0);
    let b = random_capture(&mut rng, 1, 10);
    let mut stream = encoded(&a);
    let eb = encoded(&b);
    let whole = stream.len() + eb.len();
    stream.extend(&eb);
    for cut in encoded(&a).len()..=whole {
        let mut dec = Decoder::new();
        let mut out = Decoded::default();
        dec.feed(&stream[..cut], f64::NAN, &mut out);
        dec.finish(&mut out);
        let c = dec.counters();
        let expect_b = cut >= whole - 1;
        assert_eq!(out.len(), 1 + usize::from(expect_b), "cut {cut}");
        let torn = !expect_b && cut > encoded(&a).len();
        assert_eq!(c.truncated, u64::from(torn), "cut {cut}");
        assert_eq!(c.faults(), c.truncated);
    }
}

#[test]
fn steady_decoding_allocates_nothing_new() {
    // once the output has grown, clearing and refilling it keeps its buffers
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
    let stream: Vec<u8> = (0..100u32)
        .flat_map(|k| encoded(&random_capture(&mut rng, k, u64::from(k))))
        .collect();
    let mut dec = Decoder::new();
    let mut out = Decoded::default();
    dec.feed(&stream, f64::NAN, &mut out);
    let cap = (out.samples.capacity(), out.t_s.capacity());
    let stream2: Vec<u8> = {
        let mut d2 = Vec::new();
        for k in 100..200u32 {
            let mut s = random_capture(&mut rng, k, u64::from(k));
            s.cir.truncate(0);
            s.header.n_samples = 0;
            d2.extend(encoded(&s));
        }
        d2
    };
    out.clear();
    dec.feed(&stream2, f64::NAN, &mut out);
    assert_eq!((out.samples.capacity(), out.t_s.capacity()), cap);
}
