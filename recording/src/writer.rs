//! Streams samples into `run.mcap` from a writer thread, crash-safe up to a bounded tail.
//!
//! The caller (the orchestrator's drain) only copies each sample into a batch; a writer thread
//! encodes the batches and hands each to the kernel whole, so encoding and file I/O (a slow
//! disk included) stay off the drain. Messages are written unchunked: every message is a
//! complete record in the file as soon as its batch is written, a cut-off file reads up to its
//! last complete message, and the writer keeps no per-chunk index, so its memory stays flat
//! however long the run.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, Sender, SyncSender, TryRecvError, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use imp_loop_wire::{CommandSample, ControlSample, Hello, StateSample};
use imp_schemas::Verdict;
use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};

use crate::metadata::{summary_record, RunMetadata, RUN_METADATA};
use crate::{proto, RecordingError, Topic, ENCODING};

/// A batch goes to the writer thread, if it is idle, when it holds this many state samples (or
/// a multiple of it)...
pub const BATCH_STATES: u64 = 50;
/// ... or at the first [`Recorder::hand_over`] this long after the last hand-over, so a slow
/// run reaches the disk too.
pub const HAND_OVER_INTERVAL: Duration = Duration::from_millis(10);
/// A writer still busy (held off the CPU on a loaded machine) is waited for only once the open
/// batch holds this many states: until then the drain goes on, so the loop is not held back.
pub const MAX_BATCH_STATES: u64 = 1000;
/// At any moment at most the open batch and the one being written are not yet in the file:
/// a process killed at any moment loses at most this many ticks of what it was given.
pub const MAX_LOST_TICKS: u64 = 2 * MAX_BATCH_STATES;

/// One sample as it crossed the bus, with its `log_time` [ns].
#[derive(Debug, Clone, Copy)]
enum Entry {
    State(StateSample, u64),
    Command(CommandSample, u64),
    Control(ControlSample, u64),
    Hello(Hello, u64),
    Verdict(Verdict, u64),
}

/// Writes one recording: collects samples in batches for a writer thread, which writes them
/// to the file whole. Dropping a recorder without [`Recorder::finish`] closes the file without
/// a `summary` record.
pub struct Recorder {
    path: PathBuf,
    batch: Vec<Entry>,
    states_in_batch: u64,
    last_hand_over: Instant,
    to_writer: Option<SyncSender<Vec<Entry>>>,
    /// Emptied batches back from the writer, so the run allocates none after the first few.
    recycled: Receiver<Vec<Entry>>,
    writer: Option<JoinHandle<Result<Sink, RecordingError>>>,
    /// Why the writer stopped, once it has: every later call reports it again.
    failure: Option<String>,
}

impl Recorder {
    /// Creates (or replaces) `path` and writes the header, schemas, channels and `metadata`.
    pub fn create(path: &Path, metadata: &RunMetadata) -> Result<Recorder, RecordingError> {
        let shown = path.display().to_string();
        let file = File::create(path).map_err(|source| RecordingError::Io {
            path: shown.clone(),
            source,
        })?;
        let mut sink = Sink::start(file, shown, metadata)?;
        sink.flush()?;
        // Rendezvous: a batch is handed over only to a writer that is ready for it, so at most
        // one batch is in the writer's hands and none waits in between.
        let (to_writer, batches) = mpsc::sync_channel::<Vec<Entry>>(0);
        let (recycle, recycled) = mpsc::channel();
        let writer = std::thread::Builder::new()
            .name("imp-recorder".into())
            .spawn(move || sink.write_batches(batches, recycle))
            .map_err(|source| RecordingError::Io {
                path: path.display().to_string(),
                source,
            })?;
        Ok(Recorder {
            path: path.to_path_buf(),
            batch: Vec::with_capacity(4 * BATCH_STATES as usize),
            states_in_batch: 0,
            last_hand_over: Instant::now(),
            to_writer: Some(to_writer),
            recycled,
            writer: Some(writer),
            failure: None,
        })
    }

    pub fn state(&mut self, sample: &StateSample, log_time_ns: u64) -> Result<(), RecordingError> {
        self.push(Entry::State(*sample, log_time_ns))?;
        self.states_in_batch += 1;
        // Offered again every BATCH_STATES states while the writer is busy.
        if self.states_in_batch.is_multiple_of(BATCH_STATES) {
            self.send(self.states_in_batch >= MAX_BATCH_STATES)?;
        }
        Ok(())
    }

    pub fn command(
        &mut self,
        sample: &CommandSample,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        self.push(Entry::Command(*sample, log_time_ns))
    }

    pub fn control(
        &mut self,
        sample: &ControlSample,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        self.push(Entry::Control(*sample, log_time_ns))
    }

    pub fn hello(&mut self, hello: &Hello, log_time_ns: u64) -> Result<(), RecordingError> {
        self.push(Entry::Hello(*hello, log_time_ns))
    }

    pub fn verdict(&mut self, verdict: &Verdict, log_time_ns: u64) -> Result<(), RecordingError> {
        self.push(Entry::Verdict(*verdict, log_time_ns))
    }

    /// Hands the open batch to the writer if it is idle and [`HAND_OVER_INTERVAL`] has passed
    /// since the last hand-over; called by a drain loop so a slow or stalled run still reaches
    /// the disk. Never waits. Reports a write error of the writer thread.
    pub fn hand_over(&mut self) -> Result<(), RecordingError> {
        if self.failure.is_none() && self.last_hand_over.elapsed() < HAND_OVER_INTERVAL {
            return Ok(());
        }
        self.send(false)
    }

    /// Writes what is left, the `summary` record (the run's summary.json, when there is one),
    /// the summary section and the footer.
    pub fn finish(mut self, summary_json: Option<&str>) -> Result<(), RecordingError> {
        self.close(summary_json)
    }

    fn push(&mut self, entry: Entry) -> Result<(), RecordingError> {
        self.check()?;
        self.batch.push(entry);
        Ok(())
    }

    /// The error the writer stopped with, if it has.
    fn check(&self) -> Result<(), RecordingError> {
        match &self.failure {
            None => Ok(()),
            Some(reason) => Err(RecordingError::Write {
                path: self.path.display().to_string(),
                reason: reason.clone(),
            }),
        }
    }

    /// Gives the open batch to the writer: waiting until it takes it (`wait`) or only if it is
    /// idle now.
    fn send(&mut self, wait: bool) -> Result<(), RecordingError> {
        self.check()?;
        if self.batch.is_empty() {
            return Ok(());
        }
        let Some(to_writer) = &self.to_writer else {
            return Ok(());
        };
        // An empty Vec allocates nothing: a busy writer costs no allocation per attempt.
        let batch = std::mem::take(&mut self.batch);
        let sent = match wait {
            true => to_writer.send(batch).map_err(|_| ()),
            false => match to_writer.try_send(batch) {
                Ok(()) => Ok(()),
                Err(TrySendError::Full(batch)) => {
                    // Busy: keep collecting into the same batch.
                    self.batch = batch;
                    return Ok(());
                }
                Err(TrySendError::Disconnected(_)) => Err(()),
            },
        };
        match sent {
            Ok(()) => {
                self.batch = match self.recycled.try_recv() {
                    Ok(empty) => empty,
                    Err(TryRecvError::Empty | TryRecvError::Disconnected) => {
                        Vec::with_capacity(4 * BATCH_STATES as usize)
                    }
                };
                self.states_in_batch = 0;
                self.last_hand_over = Instant::now();
                Ok(())
            }
            // The writer only hangs up when it failed: fetch its error.
            Err(()) => {
                self.to_writer = None;
                let error = match self.join() {
                    Err(error) => error,
                    Ok(_) => unreachable!("the writer runs until its channel closes"),
                };
                self.failure = Some(error.reason());
                Err(error)
            }
        }
    }

    /// Waits for the writer thread to write everything it was given and end.
    fn join(&mut self) -> Result<Sink, RecordingError> {
        self.to_writer = None;
        let writer = self.writer.take().expect("joined once");
        writer.join().expect("the recording writer does not panic")
    }

    fn close(&mut self, summary_json: Option<&str>) -> Result<(), RecordingError> {
        self.check()?;
        self.send(true)?;
        let sink = match self.join() {
            Ok(sink) => sink,
            Err(error) => {
                self.failure = Some(error.reason());
                return Err(error);
            }
        };
        sink.finish(summary_json)
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.writer.is_some() {
            let _ = self.close(None);
        }
    }
}

/// The writer thread's side: the MCAP writer and what the error messages need.
struct Sink {
    mcap: Writer<WholeBatches>,
    path: String,
    channel_ids: BTreeMap<Topic, u16>,
    /// Messages written per topic, the `sequence` of topics without a tick.
    counts: BTreeMap<Topic, u64>,
    encoded: Vec<u8>,
    /// Tick of the last state in the file, and of the last one given to the writer.
    tick_on_disk: Option<u64>,
    tick_written: Option<u64>,
}

impl Sink {
    fn start(file: File, path: String, metadata: &RunMetadata) -> Result<Sink, RecordingError> {
        let mut sink = Sink {
            mcap: WriteOptions::new()
                .use_chunks(false)
                .disable_seeking(true)
                .profile("")
                .create(WholeBatches::new(file))
                .map_err(|e| RecordingError::Write {
                    path: path.clone(),
                    reason: e.to_string(),
                })?,
            path,
            channel_ids: BTreeMap::new(),
            counts: BTreeMap::new(),
            encoded: Vec::with_capacity(256),
            tick_on_disk: None,
            tick_written: None,
        };
        let descriptor_set = proto::file_descriptor_set();
        for topic in Topic::ALL {
            let schema = sink
                .mcap
                .add_schema(topic.schema_name(), ENCODING, &descriptor_set)
                .map_err(|e| sink.error(e))?;
            let channel = sink
                .mcap
                .add_channel(schema, topic.name(), ENCODING, &BTreeMap::new())
                .map_err(|e| sink.error(e))?;
            sink.channel_ids.insert(topic, channel);
        }
        sink.mcap
            .write_metadata(&Metadata {
                name: RUN_METADATA.into(),
                metadata: metadata.to_record(),
            })
            .map_err(|e| sink.error(e))?;
        Ok(sink)
    }

    /// Writes every batch it receives, each reaching the file whole; returns itself when the
    /// channel closes, or the first error (and then hangs up).
    fn write_batches(
        mut self,
        batches: Receiver<Vec<Entry>>,
        recycle: Sender<Vec<Entry>>,
    ) -> Result<Sink, RecordingError> {
        for mut batch in batches {
            for entry in batch.drain(..) {
                self.write(entry)?;
            }
            self.flush()?;
            // The recorder may be gone already; then the batch is simply freed.
            let _ = recycle.send(batch);
        }
        Ok(self)
    }

    fn write(&mut self, entry: Entry) -> Result<(), RecordingError> {
        match entry {
            Entry::State(sample, log_time_ns) => {
                self.tick_written = Some(sample.tick);
                let message = proto::StateSample::from(&sample);
                self.message(Topic::State, Some(sample.tick), &message, log_time_ns)
            }
            Entry::Command(sample, log_time_ns) => {
                let message = proto::CommandSample::from(&sample);
                self.message(Topic::Command, Some(sample.tick), &message, log_time_ns)
            }
            Entry::Control(sample, log_time_ns) => {
                let message = proto::ControlSample::from(&sample);
                self.message(Topic::Control, None, &message, log_time_ns)
            }
            Entry::Hello(hello, log_time_ns) => {
                let message = proto::Hello::from(&hello);
                self.message(Topic::Hello, None, &message, log_time_ns)
            }
            Entry::Verdict(verdict, log_time_ns) => {
                let message = proto::Verdict::from(&verdict);
                self.message(Topic::Verdict, None, &message, log_time_ns)
            }
        }
    }

    fn message(
        &mut self,
        topic: Topic,
        tick: Option<u64>,
        message: &impl prost::Message,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        let count = self.counts.entry(topic).or_insert(0);
        // MCAP's sequence is 32 bits wide; the full tick is in the message.
        let sequence = tick.unwrap_or(*count) as u32;
        *count += 1;
        self.encoded.clear();
        message
            .encode(&mut self.encoded)
            .expect("a Vec grows to fit any message");
        let header = MessageHeader {
            channel_id: self.channel_ids[&topic],
            sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.mcap
            .write_to_known_channel(&header, &self.encoded)
            .map_err(|e| self.error(e))
    }

    /// Hands everything written so far to the file.
    fn flush(&mut self) -> Result<(), RecordingError> {
        self.mcap.flush().map_err(|e| self.error(e))?;
        self.tick_on_disk = self.tick_written;
        Ok(())
    }

    /// Writes the `summary` record, the summary section and the footer.
    fn finish(mut self, summary_json: Option<&str>) -> Result<(), RecordingError> {
        if let Some(summary) = summary_json {
            self.mcap
                .write_metadata(&summary_record(summary))
                .map_err(|e| self.error(e))?;
        }
        self.mcap.finish().map_err(|e| self.error(e))?;
        let (path, keeps) = (self.path.clone(), self.keeps());
        self.mcap
            .into_inner()
            .flush()
            .map_err(|e| RecordingError::Write {
                path,
                reason: format!("{e}; {keeps}"),
            })
    }

    /// `error`, naming the file and the ticks it keeps.
    fn error(&self, error: mcap::McapError) -> RecordingError {
        let cause = match error {
            // Its own text does not say which I/O error.
            mcap::McapError::Io(io) => io.to_string(),
            other => other.to_string(),
        };
        RecordingError::Write {
            path: self.path.clone(),
            reason: format!("{cause}; {}", self.keeps()),
        }
    }

    /// Which ticks are in the file, and which were given to the writer but are not.
    fn keeps(&self) -> String {
        let kept = match self.tick_on_disk {
            Some(tick) => format!("it keeps every message up to tick {tick}"),
            None => "it keeps no tick".to_string(),
        };
        match (self.tick_on_disk, self.tick_written) {
            (Some(on_disk), Some(written)) if written > on_disk => {
                format!("{kept}, tick {} on not written", on_disk + 1)
            }
            (None, Some(_)) => format!("{kept}, tick 0 on not written"),
            _ => kept,
        }
    }
}

/// The file under the MCAP writer: bytes collect in memory and reach the file only at
/// [`Write::flush`], which the sink calls at message boundaries. A failed write cuts the file
/// back to its last whole batch and refuses everything after it, so what is on disk stays
/// readable.
pub(crate) struct WholeBatches {
    file: File,
    pending: Vec<u8>,
    /// Bytes of whole batches in the file.
    written_bytes: u64,
    failed: bool,
}

impl WholeBatches {
    pub(crate) fn new(file: File) -> WholeBatches {
        WholeBatches {
            file,
            pending: Vec::with_capacity(64 * 1024),
            written_bytes: 0,
            failed: false,
        }
    }

    fn refused() -> io::Error {
        io::Error::other("an earlier write failed")
    }
}

impl Write for WholeBatches {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        if self.failed {
            return Err(WholeBatches::refused());
        }
        self.pending.extend_from_slice(bytes);
        Ok(bytes.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        if self.failed {
            return Err(WholeBatches::refused());
        }
        match self.file.write_all(&self.pending) {
            Ok(()) => {
                self.written_bytes += self.pending.len() as u64;
                self.pending.clear();
                Ok(())
            }
            Err(e) => {
                // A partial write may have left half a message: drop it.
                let _ = self.file.set_len(self.written_bytes);
                self.failed = true;
                self.pending = Vec::new();
                Err(e)
            }
        }
    }
}

/// The MCAP writer only asks where it is (for its metadata index and summary offsets).
impl Seek for WholeBatches {
    fn seek(&mut self, position: SeekFrom) -> io::Result<u64> {
        match position {
            SeekFrom::Current(0) => Ok(self.written_bytes + self.pending.len() as u64),
            _ => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "the recording is written front to back",
            )),
        }
    }
}
