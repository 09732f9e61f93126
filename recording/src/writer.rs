//! Streams samples into `run.mcap` as they are drained, crash-safe up to a bounded tail.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};

use crate::metadata::{RunMetadata, RUN_METADATA, SUMMARY_METADATA};
use crate::{proto, RecordingError, Topic, ENCODING};

/// A chunk is closed and written out after this many state samples...
pub const FLUSH_TICKS: u64 = 100;
/// ... or, at the latest, at the first [`Recorder::flush_if_due`] this long after the last one.
/// A process killed at any moment loses at most the open chunk: ≤ [`FLUSH_TICKS`] ticks.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(50);

/// Writes one recording. Chunks are held in memory and written whole, so a killed process
/// leaves only complete chunks (and at worst one partly written record at the very end, which
/// readers stop before).
pub struct Recorder {
    mcap: Writer<BufWriter<File>>,
    channel_ids: BTreeMap<Topic, u16>,
    /// Messages written per topic, the `sequence` of topics without a tick.
    counts: BTreeMap<Topic, u64>,
    states_since_flush: u64,
    last_flush: Instant,
    buffer: Vec<u8>,
}

impl Recorder {
    /// Creates (or replaces) `path` and writes the header, schemas, channels and `metadata`.
    pub fn create(path: &Path, metadata: &RunMetadata) -> Result<Recorder, RecordingError> {
        let file = File::create(path).map_err(|source| RecordingError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let options = WriteOptions::new()
            .compression(None)
            .disable_seeking(true)
            .profile("");
        let mut mcap = options.create(BufWriter::new(file))?;
        let descriptor_set = proto::file_descriptor_set();
        let mut channel_ids = BTreeMap::new();
        for topic in Topic::ALL {
            let schema = mcap.add_schema(topic.schema_name(), ENCODING, &descriptor_set)?;
            let channel = mcap.add_channel(schema, topic.name(), ENCODING, &BTreeMap::new())?;
            channel_ids.insert(topic, channel);
        }
        mcap.write_metadata(&Metadata {
            name: RUN_METADATA.into(),
            metadata: metadata.to_record(),
        })?;
        mcap.flush()?;
        Ok(Recorder {
            mcap,
            channel_ids,
            counts: BTreeMap::new(),
            states_since_flush: 0,
            last_flush: Instant::now(),
            buffer: Vec::with_capacity(256),
        })
    }

    pub fn state(
        &mut self,
        sample: &imp_schemas::StateSample,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        self.write(
            Topic::State,
            Some(sample.tick),
            &proto::StateSample::from(sample),
            log_time_ns,
        )?;
        self.states_since_flush += 1;
        if self.states_since_flush >= FLUSH_TICKS {
            self.flush()?;
        }
        Ok(())
    }

    pub fn command(
        &mut self,
        sample: &imp_schemas::CommandSample,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        let message = proto::CommandSample::from(sample);
        self.write(Topic::Command, Some(sample.tick), &message, log_time_ns)
    }

    pub fn control(
        &mut self,
        sample: &imp_schemas::ControlSample,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        let message = proto::ControlSample::from(sample);
        self.write(Topic::Control, None, &message, log_time_ns)
    }

    pub fn hello(
        &mut self,
        hello: &imp_schemas::Hello,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        self.write(Topic::Hello, None, &proto::Hello::from(hello), log_time_ns)
    }

    pub fn verdict(
        &mut self,
        verdict: &imp_schemas::Verdict,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        let message = proto::Verdict::from(verdict);
        self.write(Topic::Verdict, None, &message, log_time_ns)
    }

    /// Closes the open chunk if [`FLUSH_INTERVAL`] has passed since the last one; called by
    /// a drain loop so a slow or stalled run still reaches the disk.
    pub fn flush_if_due(&mut self) -> Result<(), RecordingError> {
        if self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes the `summary` record (the run's summary.json, when there is one), the summary
    /// section and the footer.
    pub fn finish(mut self, summary_json: Option<&str>) -> Result<(), RecordingError> {
        if let Some(summary) = summary_json {
            self.mcap.write_metadata(&Metadata {
                name: SUMMARY_METADATA.into(),
                metadata: BTreeMap::from([("summary_json".to_string(), summary.to_string())]),
            })?;
        }
        self.mcap.finish()?;
        let file = self.mcap.into_inner();
        file.into_inner()
            .map_err(|e| RecordingError::Write(e.into_error().into()))?;
        Ok(())
    }

    fn flush(&mut self) -> Result<(), RecordingError> {
        self.mcap.flush()?;
        self.states_since_flush = 0;
        self.last_flush = Instant::now();
        Ok(())
    }

    fn write(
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
        self.buffer.clear();
        message
            .encode(&mut self.buffer)
            .expect("a Vec grows to fit any message");
        let header = MessageHeader {
            channel_id: self.channel_ids[&topic],
            sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.mcap.write_to_known_channel(&header, &self.buffer)?;
        Ok(())
    }
}
