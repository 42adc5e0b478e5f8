//! What one capture produces: the capture record, defined once.
//!
//! [`capture_record!`] generates from one field list the per-capture struct
//! [`CaptureOutput`], the batch's structure of arrays [`BatchOutput`], the field names
//! [`CAPTURE_FIELDS`] (the order of the Python tuple and the keys of the batch dict) and the
//! typed views the pyo3 seam converts ([`Value`], [`Column`]).

/// One field's value, typed for the seam.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    F64(f64),
    U8(u8),
    Bool(bool),
}

/// One column of a batch, typed for the seam.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Column<'a> {
    F64(&'a [f64]),
    U8(&'a [u8]),
    Bool(&'a [bool]),
}

/// Field kinds the record may hold.
pub trait Field: Copy {
    fn value(self) -> Value;
    fn column(values: &[Self]) -> Column<'_>;
}

impl Field for f64 {
    fn value(self) -> Value {
        Value::F64(self)
    }
    fn column(values: &[Self]) -> Column<'_> {
        Column::F64(values)
    }
}

impl Field for u8 {
    fn value(self) -> Value {
        Value::U8(self)
    }
    fn column(values: &[Self]) -> Column<'_> {
        Column::U8(values)
    }
}

impl Field for bool {
    fn value(self) -> Value {
        Value::Bool(self)
    }
    fn column(values: &[Self]) -> Column<'_> {
        Column::Bool(values)
    }
}

macro_rules! capture_record {
    ($( $(#[doc = $doc:literal])* $name:ident: $ty:ty ),+ $(,)?) => {
        /// Everything one capture produced (NaN where a value does not exist).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct CaptureOutput {
            $( $(#[doc = $doc])* pub $name: $ty, )+
        }

        /// Outputs of a batch, one entry per capture (structure of arrays).
        #[derive(Debug, Clone, Default, PartialEq)]
        pub struct BatchOutput {
            $( pub $name: Vec<$ty>, )+
        }

        /// Field names in record order.
        pub const CAPTURE_FIELDS: &[&str] = &[$( stringify!($name) ),+];

        impl CaptureOutput {
            /// The values in [`CAPTURE_FIELDS`] order.
            pub fn values(&self) -> impl ExactSizeIterator<Item = Value> {
                [$( Field::value(self.$name) ),+].into_iter()
            }
        }

        impl BatchOutput {
            pub(crate) fn with_capacity(n: usize) -> Self {
                Self { $( $name: Vec::with_capacity(n), )+ }
            }

            pub(crate) fn push(&mut self, o: &CaptureOutput) {
                $( self.$name.push(o.$name); )+
            }

            /// The columns in [`CAPTURE_FIELDS`] order.
            pub fn columns(&self) -> impl ExactSizeIterator<Item = Column<'_>> {
                [$( <$ty as Field>::column(&self.$name) ),+].into_iter()
            }
        }
    };
}

capture_record! {
    t_s: f64,
    channel: u8,
    /// LOS peak position, bins.
    los_position_bins: f64,
    /// Phase target's position, bins.
    target_position_bins: f64,
    /// A qualifying CFAR candidate was found.
    detected: bool,
    /// Phase target's SNR, dB.
    snr_db: f64,
    /// Stage-A target's coarse distance, m.
    coarse_distance_m: f64,
    phase_rad: f64,
    dphi_rad: f64,
    /// Phase target's confidence.
    confidence: f64,
    phase_used: bool,
    distance_m: f64,
    velocity_mps: f64,
    std_m: f64,
    ess: f64,
    resampled: bool,
    /// Track state after this capture ([`TrackState`](super::TrackState) as a number:
    /// 0 acquiring, 1 tracking, 2 coasting, 3 lost).
    state: u8,
}

impl CaptureOutput {
    /// The record before stage D: every filter output NaN or false.
    pub(crate) fn empty(t_s: f64, channel: u8) -> Self {
        Self {
            t_s,
            channel,
            los_position_bins: f64::NAN,
            target_position_bins: f64::NAN,
            detected: false,
            snr_db: f64::NAN,
            coarse_distance_m: f64::NAN,
            phase_rad: f64::NAN,
            dphi_rad: f64::NAN,
            confidence: f64::NAN,
            phase_used: false,
            distance_m: f64::NAN,
            velocity_mps: f64::NAN,
            std_m: f64::NAN,
            ess: f64::NAN,
            resampled: false,
            state: 0,
        }
    }
}

impl BatchOutput {
    /// Number of captures.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True if empty.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_definition_gives_names_values_and_columns_in_the_same_order() {
        let mut o = CaptureOutput::empty(1.5, 9);
        o.detected = true;
        let values: Vec<Value> = o.values().collect();
        assert_eq!(values.len(), CAPTURE_FIELDS.len());
        assert_eq!(CAPTURE_FIELDS[0], "t_s");
        assert_eq!(values[0], Value::F64(1.5));
        assert_eq!(values[1], Value::U8(9));
        let det = CAPTURE_FIELDS
            .iter()
            .position(|&n| n == "detected")
            .unwrap();
        assert_eq!(values[det], Value::Bool(true));
        let mut b = BatchOutput::with_capacity(2);
        b.push(&o);
        b.push(&o);
        assert_eq!(b.len(), 2);
        let cols: Vec<Column> = b.columns().collect();
        assert_eq!(cols.len(), CAPTURE_FIELDS.len());
        assert_eq!(cols[det], Column::Bool(&[true, true]));
    }
}
