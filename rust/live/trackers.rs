//! One tracker per device id: several radars may share one link, and each device's captures
//! are one stream with its own filter state.

use crate::pipeline::{CaptureOutput, Ranger};
use crate::CoreResult;

use super::reader::QueuedCapture;

/// The trackers of a live run. A device's tracker is a copy of `template` made at its first
/// capture (a fresh Ranger: so every device starts as the first, with the same seed).
#[derive(Debug)]
pub struct Trackers {
    template: Ranger,
    /// By device id (0-255), boxed: most links carry one device.
    by_device: Vec<Option<Box<Ranger>>>,
}

impl Trackers {
    /// `template` must not have processed a capture (it is cloned as is).
    pub fn new(template: Ranger) -> Self {
        Trackers {
            template,
            by_device: (0..256).map(|_| None).collect(),
        }
    }

    /// Runs `capture` through its device's tracker. An error (a channel the tracker has not,
    /// non-finite samples) leaves that tracker's state unchanged.
    pub fn process(&mut self, capture: &QueuedCapture) -> CoreResult<CaptureOutput> {
        let slot = &mut self.by_device[usize::from(capture.device_id)];
        let ranger = slot.get_or_insert_with(|| Box::new(self.template.clone()));
        ranger.process(&capture.cir, capture.fp_index, capture.channel, capture.t_s)
    }

    /// Device ids that have a tracker, ascending.
    pub fn devices(&self) -> Vec<u8> {
        (0..=255u8)
            .filter(|&d| self.by_device[usize::from(d)].is_some())
            .collect()
    }
}
