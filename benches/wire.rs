//! Criterion benchmark of the wire-format decoder: a stream of 50-sample int24 capture frames
//! (332 bytes each, the firmware's usual window) through COBS, CRC-32C, parsing, sequence and
//! clock, into complex64. Throughput is reported in frames per second (elements).
//!
//! `cargo bench --bench wire -- --warm-up-time 1 --measurement-time 2`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use uwbphase_core::wire::cobs;
use uwbphase_core::wire::frame::{build_capture, CaptureHeader, FLAG_FP_VALID};
use uwbphase_core::wire::{Decoded, Decoder, SampleFormat};
use uwbphase_core::Complex32;

const FRAMES: usize = 1000;

fn stream(format: SampleFormat) -> Vec<u8> {
    let mut out = Vec::new();
    let mut raw = Vec::new();
    for k in 0..FRAMES {
        let cir: Vec<Complex32> = (0..50)
            .map(|j| {
                // accumulator-like values: int24 up to ~1e5, int16 scaled into its range
                let x = ((k * 31 + j * 17) % 2001) as f32 - 1000.0;
                let scale = if format == SampleFormat::Int16 {
                    29.0
                } else {
                    97.0
                };
                Complex32::new(x * scale, -x * (scale - 3.0))
            })
            .collect();
        let header = CaptureHeader {
            device_id: 0,
            channel: if k % 2 == 0 { 5 } else { 9 },
            format,
            flags: FLAG_FP_VALID,
            rx_timestamp: (k as u64 * 511_000_000) & ((1 << 40) - 1),
            first_path_index: 745 * 64 + 13,
            window_start: 735,
            n_samples: 50,
            preamble_symbols: 64,
        };
        raw.clear();
        build_capture(&mut raw, k as u32, &header, &cir).unwrap();
        cobs::encode_into(&raw, &mut out);
    }
    out
}

fn bench_decoder(c: &mut Criterion) {
    let mut group = c.benchmark_group("wire_decode");
    group.throughput(Throughput::Elements(FRAMES as u64));
    for (name, format) in [
        ("int24_50", SampleFormat::Int24),
        ("int16_50", SampleFormat::Int16),
        ("float32_50", SampleFormat::Float32),
    ] {
        let bytes = stream(format);
        let mut out = Decoded::default();
        group.bench_function(name, |b| {
            b.iter(|| {
                // a fresh decoder per pass (sequence numbers start over), output buffers reused
                let mut dec = Decoder::new();
                out.clear();
                dec.feed(black_box(&bytes), f64::NAN, &mut out);
                assert_eq!(out.len(), FRAMES);
                black_box(&out.samples);
            })
        });
    }
    group.finish();
}

/// The decoder's stages on one 50-sample int24 frame, to see where the time goes.
fn bench_stages(c: &mut Criterion) {
    let bytes = stream(SampleFormat::Int24);
    let piece_len = bytes.iter().position(|&b| b == 0).unwrap();
    let piece = &bytes[..piece_len];
    let mut frame = Vec::new();
    cobs::decode_into(piece, &mut frame).unwrap();
    let mut group = c.benchmark_group("wire_stage");
    group.throughput(Throughput::Elements(1));
    group.bench_function("cobs_decode_335", |b| {
        let mut out = Vec::with_capacity(8192);
        b.iter(|| cobs::decode_into(black_box(piece), &mut out))
    });
    group.bench_function("crc32c_328", |b| {
        b.iter(|| uwbphase_core::wire::crc::crc32c(black_box(&frame[..frame.len() - 4])))
    });
    group.bench_function("unpack_int24_50", |b| {
        let mut out = vec![Complex32::new(0.0, 0.0); 50];
        b.iter(|| {
            uwbphase_core::wire::samples::unpack(
                SampleFormat::Int24,
                black_box(&frame[28..frame.len() - 4]),
                &mut out,
            )
        })
    });
    group.finish();
}

criterion_group!(benches, bench_decoder, bench_stages);
criterion_main!(benches);
