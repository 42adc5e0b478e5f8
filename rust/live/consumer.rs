//! The consumer's half: what the reader queued, tracked (one tracker per device id) and
//! written to the compiled sinks as it comes, then handed over as one batch.
//!
//! With a gathering time (`gather`, when every sink is compiled and no one waits for each
//! estimate in Python), the consumer keeps taking, tracking and writing for that long after
//! the first capture before it returns: each estimate still leaves its sinks right after its
//! capture arrived; only the hand-over to Python (status, counters, an iterator) is batched,
//! so that the interpreter wakes a few times a second instead of once per frame.

use std::time::{Duration, Instant};

use crate::pipeline::CaptureOutput;
use crate::wire::Event;

use super::reader::{unix_now_s, Batch, Link, QueuedCapture, Reader};
use super::sinks::{NativeSink, Row};
use super::trackers::Trackers;

/// The trackers and the compiled sinks of a run.
#[derive(Debug)]
pub struct Consumer {
    pub trackers: Trackers,
    pub sinks: Vec<NativeSink>,
}

/// What one take handed over, oldest first.
#[derive(Debug)]
pub struct Taken {
    pub captures: Vec<QueuedCapture>,
    /// Per capture: its estimate, None when its tracker refused it (a channel it has not,
    /// non-finite samples).
    pub outputs: Vec<Option<CaptureOutput>>,
    /// Per capture: host time (Unix s) its estimate had left the compiled sinks (NaN: refused).
    pub sent_s: Vec<f64>,
    pub events: Vec<Event>,
    pub bytes: Vec<u8>,
    pub link: Link,
}

impl Consumer {
    pub fn new(trackers: Trackers) -> Self {
        Consumer {
            trackers,
            sinks: Vec::new(),
        }
    }

    /// Waits up to `timeout` for captures, tracks and writes them; then, for `gather` after
    /// the first capture, goes on with what comes (not past a lost or stopped link).
    pub fn take(&mut self, reader: &Reader, timeout: Duration, gather: Duration) -> Taken {
        let mut taken = Taken {
            captures: Vec::new(),
            outputs: Vec::new(),
            sent_s: Vec::new(),
            events: Vec::new(),
            bytes: Vec::new(),
            link: Link::Open,
        };
        let (mut wait, mut first) = (timeout, None::<Instant>);
        loop {
            let batch = reader.take(wait);
            let got = !batch.captures.is_empty();
            self.absorb(batch, &mut taken);
            if taken.link != Link::Open || gather.is_zero() {
                break;
            }
            let now = Instant::now();
            if got && first.is_none() {
                first = Some(now);
            }
            let Some(end) = first.and_then(|t0| t0.checked_add(gather)) else {
                break; // (nothing came within the timeout: an event alone, or nothing)
            };
            if now >= end {
                break;
            }
            wait = end - now;
        }
        taken
    }

    fn absorb(&mut self, batch: Batch, taken: &mut Taken) {
        for capture in batch.captures {
            let output = self.trackers.process(&capture).ok();
            let sent_s = match &output {
                Some(o) => {
                    let row = Row {
                        output: o,
                        device_id: capture.device_id,
                        arrival_s: capture.arrival_s,
                    };
                    for sink in &mut self.sinks {
                        sink.write(&row);
                    }
                    unix_now_s()
                }
                None => f64::NAN,
            };
            taken.captures.push(capture);
            taken.outputs.push(output);
            taken.sent_s.push(sent_s);
        }
        taken.events.extend(batch.events);
        taken.bytes.extend(batch.bytes);
        taken.link = batch.link;
    }
}
