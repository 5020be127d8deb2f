//! The per-frame results of a calibration ([`Frames`]): in memory, or beyond a storage's
//! limit in an unnamed temporary file, so that a calibration's memory does not grow with its
//! frames.

use std::cell::RefCell;

use boresight_calib::{CalibError, Records, Storage};

use super::{FrameBreathing, FrameFit};

/// One [`FrameFit`] as stored: `frame_id` and `line` as their bits, then time, the two
/// angles, the residual, the weight, whether the frame has a breathing part, its phase and
/// its prediction (112 bytes).
type Record = [f64; 14];

fn to_record(f: &FrameFit) -> Record {
    let (has, phase, p) = match f.breathing {
        Some(b) => (1.0, b.orbit_phase_deg, b.prediction_arcsec),
        None => (0.0, 0.0, [0.0; 3]),
    };
    let r = f.residual_arcsec;
    [
        f64::from_bits(f.frame_id),
        f64::from_bits(f.line),
        f.time_s,
        f.outer_deg,
        f.inner_deg,
        r[0],
        r[1],
        r[2],
        f.weight,
        has,
        phase,
        p[0],
        p[1],
        p[2],
    ]
}

fn from_record(r: &Record) -> FrameFit {
    FrameFit {
        frame_id: r[0].to_bits(),
        line: r[1].to_bits(),
        time_s: r[2],
        outer_deg: r[3],
        inner_deg: r[4],
        residual_arcsec: [r[5], r[6], r[7]],
        weight: r[8],
        breathing: (r[9] != 0.0).then_some(FrameBreathing {
            orbit_phase_deg: r[10],
            prediction_arcsec: [r[11], r[12], r[13]],
        }),
    }
}

/// Every frame with a camera solution of a calibration, in file order, as [`FrameFit`]s:
/// written once, then read as often as needed ([`Frames::iter`]). Reading from a spilled
/// file can fail; an iterator then ends early and [`Frames::error`] says why (a caller that
/// must know checks it after reading).
#[derive(Debug)]
pub struct Frames {
    records: RefCell<Records<Record>>,
    error: RefCell<Option<CalibError>>,
}

impl Frames {
    /// An empty list in `storage`.
    pub fn new(storage: &Storage) -> Self {
        Self {
            records: RefCell::new(storage.records("calibration frames")),
            error: RefCell::new(None),
        }
    }

    /// `frames`, in memory.
    pub fn from_vec(frames: &[FrameFit]) -> Result<Self, CalibError> {
        let mut out = Self::new(&Storage::memory());
        for f in frames {
            out.push(f)?;
        }
        Ok(out)
    }

    /// Appends a frame.
    pub fn push(&mut self, f: &FrameFit) -> Result<(), CalibError> {
        self.records.get_mut().push(to_record(f))
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.records.borrow().len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The frames in order. One reader at a time: a second iterator made while the first is
    /// alive gives nothing and sets [`Frames::error`].
    pub fn iter(&self) -> FramesIter<'_> {
        match self.records.try_borrow_mut() {
            Ok(records) => FramesIter {
                frames: self,
                records: Some(records),
                next: 0,
                chunk: Vec::new(),
                at: 0,
            },
            Err(_) => {
                self.fail(CalibError::Storage {
                    what: "calibration frames",
                    problem: "read twice at once".into(),
                });
                FramesIter {
                    frames: self,
                    records: None,
                    next: 0,
                    chunk: Vec::new(),
                    at: 0,
                }
            }
        }
    }

    /// Every frame, in memory.
    pub fn to_vec(&self) -> Result<Vec<FrameFit>, CalibError> {
        let v: Vec<FrameFit> = self.iter().collect();
        match self.error() {
            Some(e) => Err(e),
            None => Ok(v),
        }
    }

    /// The first error of a read, if any.
    pub fn error(&self) -> Option<CalibError> {
        self.error.borrow().clone()
    }

    fn fail(&self, e: CalibError) {
        if let Ok(mut slot) = self.error.try_borrow_mut() {
            slot.get_or_insert(e);
        }
    }
}

/// The reader of [`Frames::iter`].
#[derive(Debug)]
pub struct FramesIter<'a> {
    frames: &'a Frames,
    records: Option<std::cell::RefMut<'a, Records<Record>>>,
    /// Index of the first record of the next chunk.
    next: usize,
    chunk: Vec<Record>,
    /// Position in `chunk`.
    at: usize,
}

impl Iterator for FramesIter<'_> {
    type Item = FrameFit;

    fn next(&mut self) -> Option<FrameFit> {
        if self.at == self.chunk.len() {
            let records = self.records.as_mut()?;
            if let Err(e) = records.read_chunk(self.next, &mut self.chunk) {
                self.frames.fail(e);
                self.records = None;
                return None;
            }
            if self.chunk.is_empty() {
                self.records = None;
                return None;
            }
            self.next += self.chunk.len();
            self.at = 0;
        }
        let f = self.chunk.get(self.at).map(from_record);
        self.at += 1;
        f
    }
}
