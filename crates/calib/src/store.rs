//! Where the estimators keep their prepared frames between passes: in memory, or beyond a
//! byte budget in an unnamed temporary file read back in chunks.
//!
//! Every estimator reads its observations once, validating and preparing each into a
//! fixed-size record, and then makes many passes over the records (medians, reweighting,
//! Gauss-Newton iterations). With [`Storage::memory`] the records are a `Vec`, as any slice
//! of observations is; with [`Storage::spill_above`] a store that outgrows its budget moves
//! its records to a temporary file (deleted by the operating system when the store is
//! dropped, even if the process is killed) and reads them back [`CHUNK`] records at a time,
//! so that an estimator's memory stays bounded whatever the number of frames.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::PathBuf;

use bytemuck::Pod;

use crate::observation::Validator;
use crate::{CalibError, Observation};

/// Records handed out per chunk (also the write buffer of a spilled store).
pub(crate) const CHUNK: usize = 4096;

/// Whether an estimate lists its frames one by one (residuals, down-weighted frames,
/// frames without a camera) or only counts them: a list grows with the data, a count does not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PerFrame {
    /// Every list filled (what the slice functions do).
    #[default]
    Keep,
    /// The lists left empty; the counts are always given.
    CountOnly,
}

/// Where an estimator's per-frame records live between passes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Storage {
    /// Bytes a store may hold in memory before it moves to a file; `None`: never.
    limit_bytes: Option<usize>,
    /// Directory of the temporary files (`None`: the system's).
    dir: Option<PathBuf>,
}

impl Default for Storage {
    fn default() -> Self {
        Self::memory()
    }
}

impl Storage {
    /// Everything in memory (the estimators' slice functions use this).
    pub fn memory() -> Self {
        Self {
            limit_bytes: None,
            dir: None,
        }
    }

    /// Each store keeps at most `limit_bytes` in memory; beyond, its records go to an unnamed
    /// temporary file in `dir` (`None`: the system's temporary directory). An estimator has
    /// at most three stores, so its memory is bounded by about three times `limit_bytes`
    /// plus its fixed working set, whatever the number of frames.
    pub fn spill_above(limit_bytes: usize, dir: Option<PathBuf>) -> Self {
        Self {
            limit_bytes: Some(limit_bytes),
            dir,
        }
    }

    /// Keys a median may hold in memory: as many as the byte limit has room for.
    pub(crate) fn selection_limit(&self) -> usize {
        self.limit_bytes
            .map_or(usize::MAX, |b| (b / std::mem::size_of::<i64>()).max(CHUNK))
    }

    /// Whether `bytes` of working memory are within the limit of one store.
    pub(crate) fn holds(&self, bytes: usize) -> bool {
        self.limit_bytes.is_none_or(|b| bytes <= b)
    }

    pub(crate) fn store<T: Pod>(&self, what: &'static str) -> Store<T> {
        let size = std::mem::size_of::<T>().max(1);
        Store {
            what,
            memory: Vec::new(),
            file: None,
            len: 0,
            limit: self
                .limit_bytes
                .map_or(usize::MAX, |b| (b / size).max(CHUNK)),
            dir: self.dir.clone(),
        }
    }
}

impl Storage {
    /// A store of `T` records for a caller's own per-frame data (e.g. a calibration's
    /// per-frame residuals, written as the estimator hands them out), under this storage's
    /// memory limit: beyond it, in an unnamed temporary file.
    pub fn records<T: Pod>(&self, what: &'static str) -> Records<T> {
        Records(self.store(what))
    }
}

/// An append-only sequence of fixed-size records in a [`Storage`] (in memory, or beyond the
/// limit in an unnamed temporary file), read back in order as often as needed.
#[derive(Debug)]
pub struct Records<T>(Store<T>);

impl<T: Pod> Records<T> {
    /// Appends a record; a spill file that cannot be written is a
    /// [`CalibError::Storage`] naming the records.
    pub fn push(&mut self, record: T) -> Result<(), CalibError> {
        self.0.push(record)
    }

    /// Number of records.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.0.len() == 0
    }

    /// Calls `each` on every chunk of records (at most 4,096), in order.
    pub fn for_each_chunk(
        &mut self,
        each: impl FnMut(&[T]) -> Result<(), CalibError>,
    ) -> Result<(), CalibError> {
        self.0.for_each_chunk(each)
    }

    /// Calls `each` on every record, in order.
    pub fn for_each(
        &mut self,
        each: impl FnMut(&T) -> Result<(), CalibError>,
    ) -> Result<(), CalibError> {
        self.0.for_each(each)
    }

    /// Copies the records from `start` (at most 4,096 of them) into `buffer`, replacing its
    /// contents; an empty buffer past the end. For a reader that keeps its place between
    /// calls (an iterator) rather than a closure.
    pub fn read_chunk(&mut self, start: usize, buffer: &mut Vec<T>) -> Result<(), CalibError> {
        buffer.clear();
        let n = CHUNK.min(self.0.len.saturating_sub(start));
        if n == 0 {
            return Ok(());
        }
        let store = &mut self.0;
        let what = store.what;
        let io = |e: std::io::Error| CalibError::Storage {
            what,
            problem: e.to_string(),
        };
        match &mut store.file {
            None => {
                buffer.extend_from_slice(&store.memory[start..start + n]);
                Ok(())
            }
            Some(spill) => {
                if spill.writing {
                    spill
                        .file
                        .write_all(bytemuck::cast_slice(&spill.buffer))
                        .map_err(io)?;
                    spill.buffer.clear();
                    spill.writing = false;
                }
                let offset = (start * std::mem::size_of::<T>()) as u64;
                spill.file.seek(SeekFrom::Start(offset)).map_err(io)?;
                buffer.resize(n, T::zeroed());
                spill
                    .file
                    .read_exact(bytemuck::cast_slice_mut(&mut buffer[..]))
                    .map_err(io)
            }
        }
    }
}

/// What the three estimator inputs share: the validation of each observation, the count of
/// observations given (the next one's index), and the store of the prepared records.
#[derive(Debug)]
pub(crate) struct Intake<T> {
    validator: Validator,
    total: usize,
    /// The prepared records, one per observation with a camera solution.
    pub(crate) frames: Store<T>,
}

impl<T: Pod> Intake<T> {
    pub(crate) fn new(storage: &Storage, what: &'static str) -> Self {
        Self {
            validator: Validator::default(),
            total: 0,
            frames: storage.store(what),
        }
    }

    /// Observations given so far.
    pub(crate) fn total(&self) -> usize {
        self.total
    }

    /// Validates `o` (as the observation of index [`Intake::total`]), then stores the record
    /// `prepare` makes of it given that index (`None`: nothing to store, e.g. no camera
    /// solution) and counts it. A refused observation is neither stored nor counted.
    #[inline]
    pub(crate) fn push(
        &mut self,
        o: &Observation,
        prepare: impl FnOnce(usize) -> Result<Option<T>, CalibError>,
    ) -> Result<(), CalibError> {
        let index = self.total;
        self.validator.check(o, index)?;
        if let Some(record) = prepare(index)? {
            self.frames.push(record)?;
        }
        self.total += 1;
        Ok(())
    }
}

/// A spilled store's file and its buffer (pending writes, or the last chunk read).
#[derive(Debug)]
struct Spill<T> {
    file: File,
    buffer: Vec<T>,
    /// Whether `buffer` holds records not yet written (otherwise it holds a chunk read).
    writing: bool,
}

/// An append-only sequence of fixed-size records, re-readable from the start.
#[derive(Debug)]
pub(crate) struct Store<T> {
    what: &'static str,
    memory: Vec<T>,
    file: Option<Spill<T>>,
    len: usize,
    /// Records held in memory before spilling.
    limit: usize,
    dir: Option<PathBuf>,
}

impl<T: Pod> Store<T> {
    fn io(&self, e: std::io::Error) -> CalibError {
        CalibError::Storage {
            what: self.what,
            problem: e.to_string(),
        }
    }

    /// Number of records.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Whether the records have moved to a file.
    #[cfg(test)]
    pub(crate) fn spilled(&self) -> bool {
        self.file.is_some()
    }

    /// Reserves memory for `n` more records, within the memory limit.
    pub(crate) fn reserve(&mut self, n: usize) {
        if self.file.is_none() {
            let room = self.limit.saturating_sub(self.memory.len());
            self.memory.reserve(n.min(room));
        }
    }

    /// Appends a record.
    pub(crate) fn push(&mut self, record: T) -> Result<(), CalibError> {
        if self.file.is_none() && self.memory.len() < self.limit {
            self.memory.push(record);
            self.len += 1;
            return Ok(());
        }
        if self.file.is_none() {
            self.spill().map_err(|e| self.io(e))?;
        }
        let result = match &mut self.file {
            Some(spill) => Self::append(spill, record),
            None => Ok(()),
        };
        result.map_err(|e| self.io(e))?;
        self.len += 1;
        Ok(())
    }

    /// Appends records (one check for the whole slice while in memory).
    pub(crate) fn extend_from_slice(&mut self, records: &[T]) -> Result<(), CalibError> {
        if self.file.is_none() && self.memory.len() + records.len() <= self.limit {
            self.memory.extend_from_slice(records);
            self.len += records.len();
            return Ok(());
        }
        records.iter().try_for_each(|&r| self.push(r))
    }

    /// Calls `each` on every chunk of records, in order.
    pub(crate) fn for_each_chunk(
        &mut self,
        mut each: impl FnMut(&[T]) -> Result<(), CalibError>,
    ) -> Result<(), CalibError> {
        let mut chunks = self.chunks()?;
        while let Some(chunk) = chunks.next_chunk()? {
            each(chunk)?;
        }
        Ok(())
    }

    fn spill(&mut self) -> std::io::Result<()> {
        let mut file = match &self.dir {
            Some(dir) => tempfile::tempfile_in(dir)?,
            None => tempfile::tempfile()?,
        };
        file.write_all(bytemuck::cast_slice(&self.memory))?;
        self.memory = Vec::new();
        self.file = Some(Spill {
            file,
            buffer: Vec::with_capacity(CHUNK),
            writing: true,
        });
        Ok(())
    }

    fn append(spill: &mut Spill<T>, record: T) -> std::io::Result<()> {
        if !spill.writing {
            spill.file.seek(SeekFrom::End(0))?;
            spill.buffer.clear();
            spill.writing = true;
        }
        spill.buffer.push(record);
        if spill.buffer.len() == CHUNK {
            spill.file.write_all(bytemuck::cast_slice(&spill.buffer))?;
            spill.buffer.clear();
        }
        Ok(())
    }

    /// Removes every record (a spilled store keeps its file, emptied).
    pub(crate) fn clear(&mut self) -> Result<(), CalibError> {
        self.memory.clear();
        self.len = 0;
        let result = match &mut self.file {
            Some(spill) => {
                spill.buffer.clear();
                spill.writing = true;
                spill
                    .file
                    .set_len(0)
                    .and_then(|()| spill.file.seek(SeekFrom::Start(0)).map(|_| ()))
            }
            None => Ok(()),
        };
        result.map_err(|e| self.io(e))
    }

    /// A reader from the first record, handing out chunks of at most [`CHUNK`] records.
    pub(crate) fn chunks(&mut self) -> Result<Chunks<'_, T>, CalibError> {
        let result = match &mut self.file {
            Some(spill) => {
                let flushed = if spill.writing {
                    spill
                        .file
                        .write_all(bytemuck::cast_slice(&spill.buffer))
                        .map(|()| {
                            spill.buffer.clear();
                            spill.writing = false;
                        })
                } else {
                    Ok(())
                };
                flushed.and_then(|()| spill.file.seek(SeekFrom::Start(0)).map(|_| ()))
            }
            None => Ok(()),
        };
        result.map_err(|e| self.io(e))?;
        Ok(Chunks {
            store: self,
            next: 0,
        })
    }

    /// Calls `each` on every record, in order.
    pub(crate) fn for_each(
        &mut self,
        mut each: impl FnMut(&T) -> Result<(), CalibError>,
    ) -> Result<(), CalibError> {
        let mut chunks = self.chunks()?;
        while let Some(chunk) = chunks.next_chunk()? {
            chunk.iter().try_for_each(&mut each)?;
        }
        Ok(())
    }
}

impl Store<f64> {
    /// Appends `n` zeros (the distances of frames that are never reweighted).
    pub(crate) fn push_zeros(&mut self, n: usize) -> Result<(), CalibError> {
        let zeros = [0.0; CHUNK];
        let mut left = n;
        while left > 0 {
            let k = left.min(CHUNK);
            self.extend_from_slice(&zeros[..k])?;
            left -= k;
        }
        Ok(())
    }
}

/// Reads a store's records in order; see [`Store::chunks`]. Two stores of the same length
/// give chunks of the same lengths, so they can be read side by side.
#[derive(Debug)]
pub(crate) struct Chunks<'a, T> {
    store: &'a mut Store<T>,
    next: usize,
}

impl<T: Pod> Chunks<'_, T> {
    /// The next chunk, or `None` after the last record.
    pub(crate) fn next_chunk(&mut self) -> Result<Option<&[T]>, CalibError> {
        let start = self.next;
        let n = CHUNK.min(self.store.len - start);
        if n == 0 {
            return Ok(None);
        }
        self.next += n;
        let store = &mut *self.store;
        match &mut store.file {
            None => Ok(store.memory.get(start..start + n)),
            Some(spill) => {
                spill.buffer.resize(n, T::zeroed());
                let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut spill.buffer[..]);
                match spill.file.read_exact(bytes) {
                    Ok(()) => Ok(Some(&spill.buffer[..])),
                    Err(e) => Err(CalibError::Storage {
                        what: store.what,
                        problem: e.to_string(),
                    }),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn collect<T: Pod>(store: &mut Store<T>) -> Vec<T> {
        let mut out = Vec::new();
        store
            .for_each(|r| {
                out.push(*r);
                Ok(())
            })
            .unwrap();
        out
    }

    fn record(i: usize) -> [f64; 3] {
        [i as f64, -(i as f64) * 0.5, f64::from_bits(i as u64)]
    }

    #[test]
    fn a_spilled_store_reads_back_every_record_bit_for_bit_in_order() {
        // A limit of 1 byte: the store spills at its first chunk (the smallest limit).
        let storage = Storage::spill_above(1, None);
        let mut store = storage.store::<[f64; 3]>("test records");
        let n = 3 * CHUNK + 17;
        for i in 0..n {
            store.push(record(i)).unwrap();
        }
        assert!(store.spilled());
        assert_eq!(store.len(), n);
        let read = collect(&mut store);
        assert_eq!(read.len(), n);
        for (i, r) in read.iter().enumerate() {
            // Exact: the bits of every field, including the integer carried in a float.
            assert_eq!(
                r.map(f64::to_bits),
                record(i).map(f64::to_bits),
                "record {i}"
            );
        }
        // Read twice, then append and read again: passes start from the first record.
        assert_eq!(collect(&mut store), read);
        store.push(record(n)).unwrap();
        let again = collect(&mut store);
        assert_eq!(again.len(), n + 1);
        assert_eq!(again[n], record(n));
        // Cleared, it is empty and takes new records.
        store.clear().unwrap();
        assert!(collect(&mut store).is_empty());
        store.push(record(7)).unwrap();
        assert_eq!(collect(&mut store), vec![record(7)]);
    }

    #[test]
    fn two_stores_of_equal_length_give_chunks_of_equal_length() {
        let mut a = Storage::spill_above(1, None).store::<[f64; 3]>("a");
        let mut b = Storage::memory().store::<[f64; 3]>("b");
        for i in 0..(2 * CHUNK + 5) {
            a.push(record(i)).unwrap();
            b.push(record(i)).unwrap();
        }
        assert!(a.spilled() && !b.spilled());
        let (mut ca, mut cb) = (a.chunks().unwrap(), b.chunks().unwrap());
        let mut chunks = 0;
        loop {
            match (ca.next_chunk().unwrap(), cb.next_chunk().unwrap()) {
                (Some(x), Some(y)) => assert_eq!(x, y),
                (None, None) => break,
                _ => panic!("chunks of different lengths"),
            }
            chunks += 1;
        }
        assert_eq!(chunks, 3);
    }

    #[test]
    fn a_store_within_its_limit_stays_in_memory() {
        let mut store = Storage::spill_above(1 << 20, None).store::<[f64; 3]>("small");
        for i in 0..1000 {
            store.push(record(i)).unwrap();
        }
        assert!(!store.spilled());
        assert_eq!(collect(&mut store).len(), 1000);
    }

    #[test]
    fn an_unusable_spill_directory_is_a_storage_error_naming_the_store() {
        let storage = Storage::spill_above(1, Some(PathBuf::from("/nonexistent/boresight")));
        let mut store = storage.store::<[f64; 3]>("two-angle frames");
        let mut result = Ok(());
        for i in 0..=CHUNK {
            result = store.push(record(i));
            if result.is_err() {
                break;
            }
        }
        match result {
            Err(CalibError::Storage { what, .. }) => assert_eq!(what, "two-angle frames"),
            other => panic!("expected a storage error, got {other:?}"),
        }
    }

    #[test]
    fn the_limits_are_the_byte_budget_in_records_and_keys_with_a_chunk_at_least() {
        // Oracle: the budget divided by the size of a key (i64, 8 bytes) or of a record
        // ([f64; 3], 24 bytes), never below one chunk; no budget, no limit.
        let keys = 8 * (CHUNK + 123);
        assert_eq!(
            Storage::spill_above(keys, None).selection_limit(),
            CHUNK + 123
        );
        assert_eq!(
            Storage::spill_above(keys + 7, None).selection_limit(),
            CHUNK + 123
        );
        assert_eq!(Storage::spill_above(1, None).selection_limit(), CHUNK);
        assert_eq!(Storage::memory().selection_limit(), usize::MAX);
        for bytes in [0, 1, 1000, 1 << 40] {
            assert!(Storage::spill_above(1000, None).holds(bytes) == (bytes <= 1000));
            assert!(Storage::memory().holds(bytes));
        }
        assert!(Storage::memory().holds(usize::MAX));
        // A store of `[f64; 3]` under a budget of 24 (CHUNK + 50) bytes holds CHUNK + 50
        // records in memory and spills at the next one.
        let records = CHUNK + 50;
        let mut store = Storage::spill_above(24 * records + 23, None).store::<[f64; 3]>("t");
        for i in 0..records {
            store.push(record(i)).unwrap();
        }
        assert!(!store.spilled(), "within the budget");
        store.push(record(records)).unwrap();
        assert!(store.spilled(), "one record over the budget");
        assert_eq!(
            collect(&mut store),
            (0..=records).map(record).collect::<Vec<_>>()
        );
    }

    /// Every way of reading public `Records`, against the `Vec` of what was pushed.
    fn check_records(storage: &Storage, n: usize) {
        let mut records = storage.records::<[f64; 3]>("caller's records");
        assert!(records.is_empty());
        let mut pushed = Vec::new();
        for i in 0..n {
            records.push(record(i)).unwrap();
            pushed.push(record(i));
            assert_eq!(records.len(), i + 1);
            assert!(!records.is_empty());
        }
        let mut each = Vec::new();
        records
            .for_each(|r| {
                each.push(*r);
                Ok(())
            })
            .unwrap();
        assert_eq!(each, pushed, "for_each");
        let mut chunks = Vec::new();
        records
            .for_each_chunk(|c| {
                assert!(!c.is_empty() && c.len() <= CHUNK);
                chunks.extend_from_slice(c);
                Ok(())
            })
            .unwrap();
        assert_eq!(chunks, pushed, "for_each_chunk");
        // read_chunk from any start: the next at most CHUNK records, empty at or past the end.
        let mut buffer = vec![record(999_999)];
        for start in [0, 1, CHUNK - 1, CHUNK, n.saturating_sub(1), n, n + 5] {
            records.read_chunk(start, &mut buffer).unwrap();
            let end = n.min(start.saturating_add(CHUNK)).max(start.min(n));
            assert_eq!(
                buffer,
                pushed[start.min(n)..end],
                "read_chunk({start}) of {n}"
            );
        }
        // Reading interleaved with pushing: the new record is read back at the end.
        records.push(record(n)).unwrap();
        records.read_chunk(n, &mut buffer).unwrap();
        assert_eq!(buffer, vec![record(n)]);
        // An error from the caller's closure is returned, and stops the pass.
        let mut seen = 0;
        let stopped = records.for_each(|_| {
            seen += 1;
            Err(CalibError::NotFinite {
                what: "a caller's record",
            })
        });
        assert!(matches!(stopped, Err(CalibError::NotFinite { .. })));
        assert_eq!(seen, 1);
        let stopped = records.for_each_chunk(|_| Err(CalibError::NotFinite { what: "chunk" }));
        assert!(matches!(stopped, Err(CalibError::NotFinite { .. })));
    }

    #[test]
    fn records_read_back_what_was_pushed_in_memory_and_spilled() {
        for n in [1, 7, CHUNK, 2 * CHUNK + 3] {
            check_records(&Storage::memory(), n);
            check_records(&Storage::spill_above(1, None), n);
        }
    }

    #[test]
    fn extending_crosses_the_budget_into_the_file_and_reads_back_in_order() {
        // Oracle: the Vec of every record given, by push or by slice; the store spills when
        // a slice takes it over its budget (CHUNK + 10 records), and slices given after the
        // spill go to the file too.
        let records = CHUNK + 10;
        let mut store = Storage::spill_above(24 * records, None).store::<[f64; 3]>("t");
        let mut want = Vec::new();
        let slice = |a: usize, b: usize| (a..b).map(record).collect::<Vec<_>>();
        for (a, b) in [(0, 5), (5, CHUNK), (CHUNK, records)] {
            store.extend_from_slice(&slice(a, b)).unwrap();
            want.extend(slice(a, b));
        }
        assert!(!store.spilled(), "exactly at the budget");
        store
            .extend_from_slice(&slice(records, records + 3))
            .unwrap();
        want.extend(slice(records, records + 3));
        assert!(store.spilled(), "over the budget");
        // After the spill: a slice, a push, a read, a slice again.
        store.extend_from_slice(&slice(500, 510)).unwrap();
        want.extend(slice(500, 510));
        store.push(record(7)).unwrap();
        want.push(record(7));
        assert_eq!(collect(&mut store), want);
        store.extend_from_slice(&slice(0, 2 * CHUNK + 1)).unwrap();
        want.extend(slice(0, 2 * CHUNK + 1));
        assert_eq!(store.len(), want.len());
        assert_eq!(collect(&mut store), want);
        // One slice over the budget of an empty store spills it at once.
        let mut big = Storage::spill_above(24 * CHUNK, None).store::<[f64; 3]>("t");
        big.extend_from_slice(&slice(0, CHUNK + 1)).unwrap();
        assert!(big.spilled());
        assert_eq!(collect(&mut big), slice(0, CHUNK + 1));
    }

    #[test]
    fn push_zeros_appends_exactly_that_many_zeros() {
        for n in [0, 1, CHUNK, 2 * CHUNK + 1] {
            let mut store = Storage::spill_above(1, None).store::<f64>("distances");
            store.push(5.0).unwrap();
            store.push_zeros(n).unwrap();
            let all = collect(&mut store);
            assert_eq!(all.len(), n + 1);
            assert!(all[0] == 5.0 && all[1..].iter().all(|&d| d == 0.0), "{n}");
        }
    }
}
