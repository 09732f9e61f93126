//! run.mcap of a system run (docs/recording.md, "Systems"): one channel per participant,
//! `/system/<participant>`, whose message at tick k holds that participant's output values
//! as trace.csv's row k has them, in a protobuf schema generated from its port list.
//!
//! Message `imp.system.<Participant>`: `tick` (uint64, 1), `t_s` (double, 2), then one field
//! per output port in declaration order from tag 3: a scalar `double` (required, so -0.0 and
//! NaN payloads survive), an array `repeated double` (packed). Field names are the port names
//! with every character outside `[A-Za-z0-9_]` replaced by `_`; the `system` metadata record
//! keeps the real names, units and lengths. `log_time` and `publish_time` are the simulated
//! time t_k = k·dt in ns in every mode, so a run on the bus and the same run in one process
//! record the same messages; wall-clock figures are in summary.json.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use prost::encoding::{double, uint64};
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

use crate::metadata::summary_record;
use crate::writer::WholeBatches;
use crate::{RecordingError, ENCODING};

/// Name of the metadata record that describes a system recording, written before the first
/// message.
const SYSTEM_METADATA: &str = "system";
/// Protobuf package of a system recording's messages.
const SYSTEM_PACKAGE: &str = "imp.system";
/// The rows written between two hand-overs to the file: a process killed at any moment loses
/// at most this many ticks.
const SYSTEM_FLUSH_ROWS: u64 = 50;

/// One participant of a recorded system: its name and its output ports (name, unit, number of
/// values: 1 for a scalar).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RecordedParticipant {
    pub name: String,
    pub outputs: Vec<RecordedPort>,
}

/// One output port of a recorded participant.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RecordedPort {
    pub name: String,
    pub unit: Option<String>,
    /// 1 for a scalar.
    pub len: usize,
    /// An array port (recorded as `repeated double`), even of length 1.
    pub array: bool,
}

/// Writes run.mcap of a system run, one message per participant per row, synchronously:
/// whole messages reach the file every [`SYSTEM_FLUSH_ROWS`] rows and at [`finish`].
///
/// [`finish`]: SystemRecorder::finish
pub struct SystemRecorder {
    mcap: Writer<WholeBatches>,
    path: String,
    /// Per participant: its channel id, its ports' lengths and whether each is an array.
    channels: Vec<(u16, Vec<(usize, bool)>)>,
    encoded: Vec<u8>,
    rows: u64,
    last_tick_on_disk: Option<u64>,
}

impl SystemRecorder {
    /// Creates (or replaces) `path` and writes the header, one schema and channel per
    /// participant, and the `system` metadata record: `metadata` plus `participants`, a JSON
    /// list of each participant's outputs with their real names, units and lengths.
    pub fn create(
        path: &Path,
        participants: &[RecordedParticipant],
        metadata: BTreeMap<String, String>,
    ) -> Result<SystemRecorder, RecordingError> {
        let shown = path.display().to_string();
        let file = File::create(path).map_err(|source| RecordingError::Io {
            path: shown.clone(),
            source,
        })?;
        let write_error = |e: mcap::McapError| RecordingError::Write {
            path: shown.clone(),
            reason: e.to_string(),
        };
        let mut mcap = WriteOptions::new()
            .use_chunks(false)
            .disable_seeking(true)
            .profile("")
            .create(WholeBatches::new(file))
            .map_err(write_error)?;
        let mut channels = Vec::with_capacity(participants.len());
        for participant in participants {
            let (message, descriptors) = descriptor_set(participant);
            let schema = mcap
                .add_schema(&message, ENCODING, &descriptors)
                .map_err(write_error)?;
            let topic = format!("/system/{}", participant.name);
            let channel = mcap
                .add_channel(schema, &topic, ENCODING, &BTreeMap::new())
                .map_err(write_error)?;
            let ports = participant
                .outputs
                .iter()
                .map(|port| (port.len, port.array))
                .collect();
            channels.push((channel, ports));
        }
        let mut record = metadata;
        let described = serde_json::to_string(participants).expect("port lists serialise");
        record.insert("participants".into(), described);
        mcap.write_metadata(&Metadata {
            name: SYSTEM_METADATA.into(),
            metadata: record,
        })
        .map_err(write_error)?;
        mcap.flush().map_err(write_error)?;
        Ok(SystemRecorder {
            mcap,
            path: shown,
            channels,
            encoded: Vec::with_capacity(256),
            rows: 0,
            last_tick_on_disk: None,
        })
    }

    /// Records row `tick` at `t_s`: `values` are every participant's outputs in declaration
    /// order (a trace.csv row without `tick,t_s`), one message per participant.
    pub fn row(&mut self, tick: u64, t_s: f64, values: &[f64]) -> Result<(), RecordingError> {
        let time_ns = (t_s * 1e9).round() as u64;
        let mut at = 0;
        for (channel, ports) in &self.channels {
            self.encoded.clear();
            uint64::encode(1, &tick, &mut self.encoded);
            double::encode(2, &t_s, &mut self.encoded);
            for (index, &(len, array)) in ports.iter().enumerate() {
                let tag = 3 + index as u32;
                let port = &values[at..at + len];
                match array {
                    true => double::encode_packed(tag, port, &mut self.encoded),
                    false => double::encode(tag, &port[0], &mut self.encoded),
                }
                at += len;
            }
            let header = MessageHeader {
                channel_id: *channel,
                sequence: tick as u32,
                log_time: time_ns,
                publish_time: time_ns,
            };
            self.mcap
                .write_to_known_channel(&header, &self.encoded)
                .map_err(|e| self.error(e))?;
        }
        self.rows += 1;
        if self.rows.is_multiple_of(SYSTEM_FLUSH_ROWS) {
            self.mcap.flush().map_err(|e| self.error(e))?;
            self.last_tick_on_disk = Some(tick);
        }
        Ok(())
    }

    /// Writes the `summary` record (the run's summary.json), the summary section and the
    /// footer, and hands everything to the file.
    pub fn finish(mut self, summary_json: Option<&str>) -> Result<(), RecordingError> {
        if let Some(summary) = summary_json {
            self.mcap
                .write_metadata(&summary_record(summary))
                .map_err(|e| self.error(e))?;
        }
        self.mcap.finish().map_err(|e| self.error(e))?;
        let path = self.path.clone();
        self.mcap
            .into_inner()
            .flush()
            .map_err(|e| RecordingError::Write {
                path,
                reason: e.to_string(),
            })
    }

    fn error(&self, error: mcap::McapError) -> RecordingError {
        let kept = match self.last_tick_on_disk {
            Some(tick) => format!("it keeps every message up to tick {tick}"),
            None => "it keeps no tick".to_string(),
        };
        RecordingError::Write {
            path: self.path.clone(),
            reason: format!("{error}; {kept}"),
        }
    }
}

/// `text` as a protobuf identifier: every character outside `[A-Za-z0-9_]` becomes `_`, and a
/// leading digit gets a `_` before it.
fn identifier(text: &str) -> String {
    let mut name: String = text
        .chars()
        .map(|c| match c.is_ascii_alphanumeric() {
            true => c,
            false => '_',
        })
        .collect();
    if name.is_empty() || name.starts_with(|c: char| c.is_ascii_digit()) {
        name.insert(0, '_');
    }
    name
}

/// The fully qualified message name of `participant`'s outputs and the encoded
/// `FileDescriptorSet` that defines it.
fn descriptor_set(participant: &RecordedParticipant) -> (String, Vec<u8>) {
    let message = identifier(&participant.name);
    let field =
        |name: &str, number: usize, kind: Type, label: Label, packed: bool| FieldDescriptorProto {
            name: Some(name.to_string()),
            json_name: Some(name.to_string()),
            number: Some(number as i32),
            label: Some(label as i32),
            r#type: Some(kind as i32),
            options: packed.then(|| prost_types::FieldOptions {
                packed: Some(true),
                ..Default::default()
            }),
            ..Default::default()
        };
    let mut fields = vec![
        field("tick", 1, Type::Uint64, Label::Required, false),
        field("t_s", 2, Type::Double, Label::Required, false),
    ];
    for (index, port) in participant.outputs.iter().enumerate() {
        let (label, packed) = match port.array {
            true => (Label::Repeated, true),
            false => (Label::Required, false),
        };
        fields.push(field(
            &identifier(&port.name),
            3 + index,
            Type::Double,
            label,
            packed,
        ));
    }
    let set = FileDescriptorSet {
        file: vec![FileDescriptorProto {
            name: Some(format!("imp/system/{message}.proto")),
            package: Some(SYSTEM_PACKAGE.into()),
            message_type: vec![DescriptorProto {
                name: Some(message.clone()),
                field: fields,
                ..Default::default()
            }],
            syntax: Some("proto2".into()),
            ..Default::default()
        }],
    };
    (
        format!("{SYSTEM_PACKAGE}.{message}"),
        prost::Message::encode_to_vec(&set),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_are_protobuf_names() {
        assert_eq!(identifier("plant"), "plant");
        assert_eq!(identifier("my-sensor.out[1]"), "my_sensor_out_1_");
        assert_eq!(identifier("2nd"), "_2nd");
    }
}
