use std::collections::BTreeMap;
use std::path::Path;

use imp_loop_wire::{CommandSample, ControlSample, Hello, Role, StateSample};
use imp_schemas::{StopReason, Verdict};

use crate::{MachineInfo, Recorder, Recording, RecordingError, RunMetadata, RunMode, Topic};

fn metadata() -> RunMetadata {
    RunMetadata {
        scenario_name: "pi".into(),
        scenario_toml: "duration_s = 1.0\n[controller]\nkind = \"pi\"\n".into(),
        scenario_overrides: vec!["bus.pacing=afap".into(), "duration_s=0.5".into()],
        schema_version: imp_schemas::SCHEMA_VERSION,
        program_version: "0.1.0".into(),
        mode: RunMode::MultiProcess,
        bus: BTreeMap::from([("pacing".into(), "afap".into())]),
        machine: MachineInfo::this_machine(),
    }
}

/// A state whose f64 fields are awkward on purpose: a NaN with a payload, a negative NaN,
/// -0.0, subnormals, infinities.
fn state(tick: u64) -> StateSample {
    StateSample {
        flags: 0,
        tick,
        t_s: tick as f64 * 1e-3,
        reference: -0.0,
        velocity: f64::from_bits(0x7FF8_0000_DEAD_BEEF),
        pressure: f64::from_bits(0xFFF0_0000_0000_0001),
        valve_area: f64::MIN_POSITIVE / 3.0,
        position: f64::NEG_INFINITY,
        disturbance: 1.0 / 3.0 + tick as f64,
        shaft_torque_nm: f64::NAN,
        hydraulic_power_w: f64::MAX,
        pump_efficiency: -f64::EPSILON,
        published_ns: 1_000_000 + tick * 1000,
        prev_command_received_ns: u64::MAX,
        prev_loop_latency_ns: tick,
        ..StateSample::default()
    }
}

fn command(tick: u64) -> CommandSample {
    CommandSample::new(
        tick,
        f64::from_bits(0x8000_0000_0000_0000 | tick),
        1_000_500 + tick * 1000,
    )
}

/// Bit patterns of every f64 field, so NaN compares equal to itself.
fn state_bits(s: &StateSample) -> Vec<u64> {
    [
        s.t_s,
        s.reference,
        s.velocity,
        s.pressure,
        s.valve_area,
        s.position,
        s.disturbance,
        s.shaft_torque_nm,
        s.hydraulic_power_w,
        s.pump_efficiency,
    ]
    .iter()
    .map(|v| v.to_bits())
    .chain([
        s.schema_version as u64,
        s.flags as u64,
        s.tick,
        s.published_ns,
        s.prev_command_received_ns,
        s.prev_loop_latency_ns,
    ])
    .collect()
}

const TICKS: u64 = 250;

fn write_run(path: &Path) {
    let mut recorder = Recorder::create(path, &metadata()).unwrap();
    recorder
        .hello(&Hello::new(Role::Plant, 42, 7, "plant"), 10)
        .unwrap();
    recorder
        .verdict(&Verdict::new(7, true, "welcome"), 11)
        .unwrap();
    recorder.control(&ControlSample::heartbeat(12), 12).unwrap();
    for tick in 0..TICKS {
        recorder
            .state(&state(tick), state(tick).published_ns)
            .unwrap();
        recorder
            .command(&command(tick), command(tick).published_ns)
            .unwrap();
    }
    recorder
        .control(&ControlSample::stop(StopReason::Completed, 99), 99)
        .unwrap();
    recorder.finish(Some("{\"steps\": 250}")).unwrap();
}

#[test]
fn every_bit_and_field_survives_the_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_run(&path);
    let recording = Recording::read(&path)
        .unwrap()
        .require_complete(&path)
        .unwrap();
    assert_eq!(recording.metadata, metadata());
    assert_eq!(recording.summary_json.as_deref(), Some("{\"steps\": 250}"));
    assert_eq!(recording.states.len() as u64, TICKS);
    for (tick, stamped) in recording.states.iter().enumerate() {
        let sent = state(tick as u64);
        assert_eq!(state_bits(&stamped.sample), state_bits(&sent));
        assert_eq!(stamped.log_time_ns, sent.published_ns);
    }
    for (tick, stamped) in recording.commands.iter().enumerate() {
        let sent = command(tick as u64);
        assert_eq!(stamped.sample.command.to_bits(), sent.command.to_bits());
        assert_eq!(stamped.sample.tick, sent.tick);
        assert_eq!(stamped.sample.published_ns, sent.published_ns);
    }
    assert_eq!(recording.controls.len(), 2);
    assert_eq!(
        recording.controls[1].sample,
        ControlSample::stop(StopReason::Completed, 99)
    );
    let counts: Vec<u64> = Topic::ALL
        .iter()
        .map(|t| recording.channels.get(t).map_or(0, |c| c.messages))
        .collect();
    assert_eq!(counts, vec![TICKS, TICKS, 2, 1, 1]);
}

#[test]
fn a_recording_cut_anywhere_reads_up_to_its_last_complete_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    // A killed writer leaves a prefix of what a finished one writes: read prefixes up to one
    // that lacks only the end of the footer.
    write_run(&path);
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    let mut previous = 0;
    for len in (mcap::MAGIC.len()..bytes.len())
        .step_by(97)
        .chain([bytes.len() - mcap::MAGIC.len() - 1])
    {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        match Recording::read(&cut) {
            Ok(recording) => {
                assert!(recording.truncation.is_some());
                let states = recording.states.len();
                assert!(states >= previous, "a longer prefix never reads less");
                previous = states;
                for (tick, stamped) in recording.states.iter().enumerate() {
                    assert_eq!(state_bits(&stamped.sample), state_bits(&state(tick as u64)));
                }
                assert!(matches!(
                    recording.require_complete(&cut),
                    Err(RecordingError::Truncated { .. })
                ));
            }
            // Cut before the run metadata is complete.
            Err(RecordingError::Truncated { reason, .. }) => {
                assert_eq!(previous, 0);
                assert!(reason.contains("`run` metadata"), "{reason}");
            }
            Err(other) => panic!("cut at {len}: {other}"),
        }
    }
    assert_eq!(
        previous as u64, TICKS,
        "the last prefix holds every message"
    );
}

#[test]
fn foreign_files_and_other_schema_versions_are_refused_with_a_reason() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("trace.csv");
    std::fs::write(&text, "tick,t_s\n0,0\n").unwrap();
    let error = Recording::read(&text).unwrap_err();
    assert!(matches!(error, RecordingError::Foreign { .. }), "{error}");
    assert!(error.to_string().contains("magic"), "{error}");

    let other = dir.path().join("other.mcap");
    let mut writer = mcap::Writer::new(std::fs::File::create(&other).unwrap()).unwrap();
    let channel = writer
        .add_channel(0, "/camera", "json", &BTreeMap::new())
        .unwrap();
    writer
        .write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: 0,
                log_time: 0,
                publish_time: 0,
            },
            b"{}",
        )
        .unwrap();
    writer.finish().unwrap();
    drop(writer);
    let error = Recording::read(&other).unwrap_err();
    assert!(error.to_string().contains("/camera"), "{error}");

    let newer = dir.path().join("newer.mcap");
    let mut future = metadata();
    future.schema_version += 1;
    Recorder::create(&newer, &future)
        .unwrap()
        .finish(None)
        .unwrap();
    let error = Recording::read(&newer).unwrap_err();
    assert!(
        matches!(error, RecordingError::SchemaVersion { found, .. } if found == future.schema_version),
        "{error}"
    );
}

#[test]
fn a_damaged_message_is_reported_where_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_run(&path);
    let mut bytes = std::fs::read(&path).unwrap();
    // Overwrite the key byte of the first state message's `velocity` field (tag 6, fixed64:
    // 0x31) with an invalid wire type, inside the data section.
    let key = bytes
        .windows(9)
        .position(|w| w[0] == 0x31 && w[1..] == 0x7FF8_0000_DEAD_BEEFu64.to_le_bytes())
        .unwrap();
    bytes[key] = 0x37;
    std::fs::write(&path, &bytes).unwrap();
    let error = Recording::read(&path).unwrap_err();
    assert!(matches!(error, RecordingError::Corrupt { .. }), "{error}");
    assert!(error.to_string().contains("/imp/state"), "{error}");
}

#[test]
fn a_failed_write_names_the_file_and_what_it_keeps() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        return;
    }
    let error = Recorder::create(full, &metadata())
        .err()
        .expect("/dev/full refuses every write");
    let text = error.to_string();
    assert!(matches!(error, RecordingError::Write { .. }), "{text}");
    assert!(text.starts_with("writing /dev/full: "), "{text}");
    assert!(text.contains("No space left on device"), "{text}");
    assert!(text.contains("it keeps no tick"), "{text}");
}
