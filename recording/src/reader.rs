//! Reads a recording back, checking that it is ours, of this schema version and intact.

use std::collections::BTreeMap;
use std::path::Path;

use mcap::read::ChunkFlattener;
use mcap::records::Record;
use prost::Message;

use crate::metadata::{RunMetadata, RUN_METADATA, SUMMARY_METADATA};
use crate::{proto, RecordingError, Topic, ENCODING};

/// A decoded sample with the recording's `log_time` [ns].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    pub log_time_ns: u64,
    pub sample: T,
}

/// Messages of one channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ChannelStats {
    pub messages: u64,
    pub first_log_time_ns: Option<u64>,
    pub last_log_time_ns: Option<u64>,
}

/// Everything a recording holds, decoded.
#[derive(Debug, Clone)]
pub struct Recording {
    pub metadata: RunMetadata,
    /// The run's summary.json text (absent when the recorder was killed before the end).
    pub summary_json: Option<String>,
    pub states: Vec<Stamped<imp_loop_wire::StateSample>>,
    pub commands: Vec<Stamped<imp_loop_wire::CommandSample>>,
    pub controls: Vec<Stamped<imp_loop_wire::ControlSample>>,
    pub channels: BTreeMap<Topic, ChannelStats>,
    /// Why reading stopped before the footer, if it did: the file was cut off (a killed or
    /// failed recorder). Everything before that point is above.
    pub truncation: Option<String>,
}

impl Recording {
    /// Reads `path` whole. A file cut off mid-way is returned with [`Recording::truncation`]
    /// set; a file that is not ours, of another schema version, or damaged inside is an error.
    pub fn read(path: &Path) -> Result<Recording, RecordingError> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
            path: shown.clone(),
            source,
        })?;
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(RecordingError::Foreign {
                path: shown,
                reason: "it does not start with the MCAP magic bytes".into(),
            });
        }
        let mut reader = Reader::new(shown.clone());
        let records = ChunkFlattener::new(&bytes).map_err(|e| reader.corrupt(e.to_string()))?;
        for record in records {
            match record {
                Ok(record) => {
                    if reader.take(record)? {
                        break;
                    }
                }
                Err(e) => {
                    reader.truncation = Some(format!("{e} after {}", reader.position()));
                    break;
                }
            }
        }
        if reader.truncation.is_none() && !reader.footer_seen {
            reader.truncation = Some(format!("no footer after {}", reader.position()));
        }
        reader.into_recording()
    }

    /// The recording, or the reason it is incomplete.
    pub fn require_complete(self, path: &Path) -> Result<Recording, RecordingError> {
        match &self.truncation {
            None => Ok(self),
            Some(reason) => Err(RecordingError::Truncated {
                path: path.display().to_string(),
                reason: reason.clone(),
            }),
        }
    }
}

/// Accumulates records in file order.
struct Reader {
    path: String,
    topics: BTreeMap<u16, Topic>,
    schemas: BTreeMap<u16, (String, String)>,
    run: Option<BTreeMap<String, String>>,
    summary_json: Option<String>,
    states: Vec<Stamped<imp_loop_wire::StateSample>>,
    commands: Vec<Stamped<imp_loop_wire::CommandSample>>,
    controls: Vec<Stamped<imp_loop_wire::ControlSample>>,
    channels: BTreeMap<Topic, ChannelStats>,
    statistics: Option<BTreeMap<u16, u64>>,
    footer_seen: bool,
    truncation: Option<String>,
}

impl Reader {
    fn new(path: String) -> Reader {
        Reader {
            path,
            topics: BTreeMap::new(),
            schemas: BTreeMap::new(),
            run: None,
            summary_json: None,
            states: Vec::new(),
            commands: Vec::new(),
            controls: Vec::new(),
            channels: BTreeMap::new(),
            statistics: None,
            footer_seen: false,
            truncation: None,
        }
    }

    fn corrupt(&self, reason: String) -> RecordingError {
        RecordingError::Corrupt {
            path: self.path.clone(),
            reason,
        }
    }

    fn foreign(&self, reason: String) -> RecordingError {
        RecordingError::Foreign {
            path: self.path.clone(),
            reason,
        }
    }

    /// Where reading is: the last complete message.
    fn position(&self) -> String {
        let messages: u64 = self.channels.values().map(|c| c.messages).sum();
        match self.states.last() {
            Some(last) => format!(
                "{messages} complete messages (last state: tick {})",
                last.sample.tick
            ),
            None => format!("{messages} complete messages"),
        }
    }

    /// Takes one record; `true` once the footer is read.
    fn take(&mut self, record: Record<'_>) -> Result<bool, RecordingError> {
        match record {
            Record::Schema { header, data: _ } => {
                self.schemas
                    .insert(header.id, (header.name.clone(), header.encoding.clone()));
            }
            Record::Channel(channel) => {
                let topic = Topic::from_name(&channel.topic)
                    .ok_or_else(|| self.foreign(format!("it has a channel `{}`", channel.topic)))?;
                let expected = (topic.schema_name().to_string(), ENCODING.to_string());
                if self.schemas.get(&channel.schema_id) != Some(&expected)
                    || channel.message_encoding != ENCODING
                {
                    return Err(self.foreign(format!(
                        "channel `{}` is not {} in {ENCODING}",
                        channel.topic,
                        topic.schema_name()
                    )));
                }
                self.topics.insert(channel.id, topic);
            }
            Record::Message { header, data } => {
                let topic = *self.topics.get(&header.channel_id).ok_or_else(|| {
                    self.corrupt(format!(
                        "a message after {} names unknown channel {}",
                        self.position(),
                        header.channel_id
                    ))
                })?;
                self.decode(topic, header.log_time, &data)?;
                let stats = self.channels.entry(topic).or_default();
                stats.messages += 1;
                stats.first_log_time_ns.get_or_insert(header.log_time);
                stats.last_log_time_ns = Some(header.log_time);
            }
            Record::Metadata(metadata) if metadata.name == RUN_METADATA => {
                self.run = Some(metadata.metadata);
            }
            Record::Metadata(metadata) if metadata.name == SUMMARY_METADATA => {
                self.summary_json = metadata.metadata.get("summary_json").cloned();
            }
            Record::Statistics(statistics) => {
                self.statistics = Some(statistics.channel_message_counts);
            }
            Record::Footer(_) => {
                self.footer_seen = true;
                return Ok(true);
            }
            _ => {}
        }
        Ok(false)
    }

    fn decode(
        &mut self,
        topic: Topic,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let bad = |e: prost::DecodeError| {
            self.corrupt(format!(
                "message {} on {} after {} does not decode: {e}",
                self.channels.get(&topic).map_or(0, |c| c.messages),
                topic.name(),
                self.position()
            ))
        };
        match topic {
            Topic::State => {
                let message = proto::StateSample::decode(data).map_err(bad)?;
                self.states.push(Stamped {
                    log_time_ns,
                    sample: (&message).into(),
                });
            }
            Topic::Command => {
                let message = proto::CommandSample::decode(data).map_err(bad)?;
                self.commands.push(Stamped {
                    log_time_ns,
                    sample: (&message).into(),
                });
            }
            Topic::Control => {
                let message = proto::ControlSample::decode(data).map_err(bad)?;
                self.controls.push(Stamped {
                    log_time_ns,
                    sample: (&message).into(),
                });
            }
            Topic::Hello => {
                proto::Hello::decode(data).map_err(bad)?;
            }
            Topic::Verdict => {
                proto::Verdict::decode(data).map_err(bad)?;
            }
        }
        Ok(())
    }

    fn into_recording(self) -> Result<Recording, RecordingError> {
        let Some(run) = self.run.as_ref() else {
            return Err(match &self.truncation {
                Some(reason) => RecordingError::Truncated {
                    path: self.path.clone(),
                    reason: format!(
                        "cut off before its `{RUN_METADATA}` metadata record: {reason}"
                    ),
                },
                None => self.foreign(format!("no `{RUN_METADATA}` metadata record")),
            });
        };
        let metadata = RunMetadata::from_record(run).map_err(|e| self.corrupt(e.to_string()))?;
        if metadata.schema_version != imp_schemas::SCHEMA_VERSION {
            return Err(RecordingError::SchemaVersion {
                path: self.path,
                found: metadata.schema_version,
                expected: imp_schemas::SCHEMA_VERSION,
            });
        }
        if let Some(counts) = &self.statistics {
            for (id, topic) in &self.topics {
                let read = self.channels.get(topic).map_or(0, |c| c.messages);
                let counted = counts.get(id).copied().unwrap_or(0);
                if read != counted {
                    return Err(self.corrupt(format!(
                        "{} holds {read} messages, its statistics record says {counted}",
                        topic.name()
                    )));
                }
            }
        }
        Ok(Recording {
            metadata,
            summary_json: self.summary_json,
            states: self.states,
            commands: self.commands,
            controls: self.controls,
            channels: self.channels,
            truncation: self.truncation,
        })
    }
}
