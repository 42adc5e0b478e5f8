//! One counter per fault kind, so that nothing a link loses goes unseen.
//!
//! Every piece of bytes between two `0x00` (every datagram) that is not an intact frame adds
//! exactly one to exactly one of the frame-fault counters (`crc` ... `truncated`). The sequence
//! counters say what the sequence numbers of the intact frames tell: frames lost on the way
//! (`seq_gaps` events, `frames_missing` in total), repeated (`duplicates`, dropped), late
//! (`reordered`, dropped: the tracker needs captures in time order) and device restarts.

/// Counts of a decoder since it was made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WireCounters {
    /// Bytes fed (stream bytes or datagram bytes).
    pub bytes: u64,
    /// Intact frames delivered, of any kind.
    pub frames: u64,
    pub captures: u64,
    pub hellos: u64,
    pub statuses: u64,
    pub log_headers: u64,
    /// CRC-32C mismatch (corruption).
    pub crc: u64,
    /// Unknown magic.
    pub magic: u64,
    /// A protocol version this decoder does not speak.
    pub version: u64,
    /// Unknown frame kind.
    pub kind: u64,
    /// Body length disagrees with the header, or a frame above 8192 bytes.
    pub length: u64,
    /// A field outside its domain (unknown sample format, RX timestamp above 40 bits).
    pub field: u64,
    /// A frame cut short: shorter than its header says, a COBS code running past the end,
    /// shorter than a header, or the torn tail at the end of a stream.
    pub truncated: u64,
    /// Intact frames repeating the previous sequence number of their device (dropped).
    pub duplicates: u64,
    /// Intact frames older than the last one of their device (dropped).
    pub reordered: u64,
    /// Jumps forward in a device's sequence numbers.
    pub seq_gaps: u64,
    /// Sequence numbers skipped by those jumps.
    pub frames_missing: u64,
    /// A device's sequence jumped back by more than [`super::decoder::REORDER_WINDOW`]: taken
    /// as a restart (frames accepted, sequence followed from there).
    pub restarts: u64,
}

impl WireCounters {
    /// Faulty frames (pieces that were not intact frames), over every fault kind.
    pub fn faults(&self) -> u64 {
        self.crc + self.magic + self.version + self.kind + self.length + self.field + self.truncated
    }

    /// Every counter by name, in a fixed order (the Python layer's dictionary).
    pub fn named(&self) -> [(&'static str, u64); 18] {
        [
            ("bytes", self.bytes),
            ("frames", self.frames),
            ("captures", self.captures),
            ("hellos", self.hellos),
            ("statuses", self.statuses),
            ("log_headers", self.log_headers),
            ("crc", self.crc),
            ("magic", self.magic),
            ("version", self.version),
            ("kind", self.kind),
            ("length", self.length),
            ("field", self.field),
            ("truncated", self.truncated),
            ("duplicates", self.duplicates),
            ("reordered", self.reordered),
            ("seq_gaps", self.seq_gaps),
            ("frames_missing", self.frames_missing),
            ("restarts", self.restarts),
        ]
    }
}
