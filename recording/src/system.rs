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

use mcap::records::{MessageHeader, Metadata, Record};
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
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecordedParticipant {
    pub name: String,
    pub outputs: Vec<RecordedPort>,
}

/// One output port of a recorded participant.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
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

/// One row of a system recording: trace.csv's row of that tick.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemRow {
    pub tick: u64,
    pub t_s: f64,
    /// Every participant's outputs, in declaration order.
    pub values: Vec<f64>,
}

/// A system run's run.mcap read back: its `system` record, the participants' port lists and
/// every row whose messages are all in the file.
#[derive(Debug, Clone)]
pub struct SystemRecording {
    /// The `system` record's entries but `participants`.
    pub metadata: BTreeMap<String, String>,
    pub participants: Vec<RecordedParticipant>,
    pub rows: Vec<SystemRow>,
    /// The run's summary.json text (absent when the run did not end cleanly).
    pub summary_json: Option<String>,
}

impl SystemRecording {
    /// Reads `path` whole, if it is a system's recording (an MCAP file with a `system`
    /// record); a file cut off ends at its last whole row. `None` for any other file, which is
    /// the loop's reader's to judge.
    pub fn read(path: &Path) -> Result<Option<SystemRecording>, RecordingError> {
        let shown = path.display().to_string();
        let corrupt = |reason: String| RecordingError::Foreign {
            path: shown.clone(),
            reason,
        };
        let Ok(bytes) = std::fs::read(path) else {
            return Ok(None);
        };
        let Ok(records) = mcap::read::ChunkFlattener::new(&bytes) else {
            return Ok(None);
        };
        let mut metadata = None;
        let mut summary_json = None;
        let mut channels: BTreeMap<u16, String> = BTreeMap::new();
        let mut messages: Vec<(u16, Vec<u8>)> = Vec::new();
        for record in records.map_while(Result::ok) {
            match record {
                Record::Channel(channel) => {
                    channels.insert(channel.id, channel.topic.clone());
                }
                Record::Message { header, data } => {
                    messages.push((header.channel_id, data.to_vec()))
                }
                Record::Metadata(m) if m.name == SYSTEM_METADATA => metadata = Some(m.metadata),
                Record::Metadata(m) if m.name == crate::SUMMARY_METADATA => {
                    summary_json = m.metadata.get("summary_json").cloned();
                }
                _ => {}
            }
        }
        let Some(mut metadata) = metadata else {
            return Ok(None);
        };
        let participants: Vec<RecordedParticipant> = metadata
            .remove("participants")
            .ok_or_else(|| corrupt("its `system` record lists no participants".into()))
            .and_then(|text| {
                serde_json::from_str(&text).map_err(|e| corrupt(format!("participants: {e}")))
            })?;
        // Each participant's channel, and where its values go in a row.
        let mut offset = 0;
        let mut layout = BTreeMap::new();
        for (index, participant) in participants.iter().enumerate() {
            let topic = format!("/system/{}", participant.name);
            let id = channels
                .iter()
                .find(|(_, t)| **t == topic)
                .map(|(id, _)| *id)
                .ok_or_else(|| corrupt(format!("no channel {topic}")))?;
            layout.insert(id, (index, offset));
            offset += participant
                .outputs
                .iter()
                .map(|port| port.len)
                .sum::<usize>();
        }
        let width = offset;
        let mut rows: Vec<SystemRow> = Vec::new();
        let mut filled: Vec<usize> = Vec::new();
        for (channel, data) in messages {
            let Some(&(index, offset)) = layout.get(&channel) else {
                continue;
            };
            let participant = &participants[index];
            let (tick, t_s, values) = decode(participant, &data)
                .map_err(|e| corrupt(format!("a message of {}: {e}", participant.name)))?;
            let at = tick as usize;
            if at == rows.len() {
                rows.push(SystemRow {
                    tick,
                    t_s,
                    values: vec![f64::NAN; width],
                });
                filled.push(0);
            }
            let row = rows
                .get_mut(at)
                .ok_or_else(|| corrupt(format!("tick {tick} out of order")))?;
            row.values[offset..offset + values.len()].copy_from_slice(&values);
            filled[at] += 1;
        }
        // A row is whole once every participant's message of it is in.
        let whole = filled
            .iter()
            .take_while(|&&count| count == participants.len())
            .count();
        rows.truncate(whole);
        Ok(Some(SystemRecording {
            metadata,
            participants,
            rows,
            summary_json,
        }))
    }
}

/// One message of `participant`: (tick, t_s, its output values in port order).
fn decode(
    participant: &RecordedParticipant,
    mut data: &[u8],
) -> Result<(u64, f64, Vec<f64>), String> {
    use prost::encoding::{decode_key, DecodeContext};
    let (mut tick, mut t_s) = (0, 0.0);
    let mut ports: Vec<Vec<f64>> = vec![Vec::new(); participant.outputs.len()];
    while !data.is_empty() {
        let (tag, wire_type) = decode_key(&mut data).map_err(|e| e.to_string())?;
        let context = DecodeContext::default();
        let merged = match tag {
            1 => uint64::merge(wire_type, &mut tick, &mut data, context),
            2 => double::merge(wire_type, &mut t_s, &mut data, context),
            tag => {
                let port = ports
                    .get_mut(tag as usize - 3)
                    .ok_or_else(|| format!("field {tag} is beyond the port list"))?;
                double::merge_repeated(wire_type, port, &mut data, context)
            }
        };
        merged.map_err(|e| e.to_string())?;
    }
    let mut values = Vec::new();
    for (port, recorded) in participant.outputs.iter().zip(ports) {
        if recorded.len() != port.len {
            return Err(format!(
                "port `{}` has {} values, its port list says {}",
                port.name,
                recorded.len(),
                port.len
            ));
        }
        values.extend(recorded);
    }
    Ok((tick, t_s, values))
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
