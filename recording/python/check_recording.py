#!/usr/bin/env python3
"""Independent check of a run's run.mcap against its trace.csv and summary.json.

Reads the recording with the PyPI `mcap` package and decodes every message through the
protobuf schema embedded in the file (`mcap-protobuf-support`), without any code of this
project. Checks:
  * the `run` metadata (schema version, mode, scenario text) and the channels;
  * message counts: one state per tick plus the final state, one command per tick, one Start,
    one Stop last (multi-process), hello/verdict pairs;
  * every trace.csv value against the recorded state and command of its tick, bit for bit
    (trace.csv prints shortest round-trip floats, so float() gives the exact f64 back);
  * log_time: the sample's own publish time (multi-process) or k*dt (in-process);
  * the `summary` metadata record equals summary.json, and its tick counts match.
Prints one line per check group and exits non-zero on the first mismatch.
Usage: check_recording.py RUN_DIR SCHEMA_VERSION
"""
import csv
import json
import math
import struct
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

STATE_FIELDS = ["t_s", "reference", "velocity", "pressure", "valve_area", "disturbance",
                "position", "shaft_torque_nm", "hydraulic_power_w", "pump_efficiency"]


def fail(message):
    print(f"FAIL: {message}")
    sys.exit(1)


def same_f64(recorded, text):
    """`text` is Rust's shortest round-trip form of an f64 (NaN, inf, -inf included)."""
    expected = float(text)
    if math.isnan(expected):
        return math.isnan(recorded)
    return struct.pack("<d", recorded) == struct.pack("<d", expected)


def main(run_dir, schema_version):
    run_dir = Path(run_dir)
    with open(run_dir / "run.mcap", "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary_section = reader.get_summary()
        metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
        messages = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            if schema.encoding != "protobuf" or channel.message_encoding != "protobuf":
                fail(f"{channel.topic} is not protobuf")
            messages.setdefault(channel.topic, []).append((message, decoded))
    if summary_section is None:
        fail("no summary section (recording not finished)")

    run = metadata.get("run")
    if run is None:
        fail("no run metadata")
    mode = run["mode"]
    print(f"metadata: mode {mode}, schema v{run['schema_version']}, "
          f"program {run['program_version']}, {run['machine.cpu_model']}")
    if int(run["schema_version"]) != schema_version:
        fail(f"schema version {run['schema_version']}")

    with open(run_dir / "trace.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    summary_text = (run_dir / "summary.json").read_text()
    summary = json.loads(summary_text)
    recorded_summary = metadata.get("summary", {}).get("summary_json")
    if recorded_summary is None or json.loads(recorded_summary) != summary:
        fail("the recording's summary record differs from summary.json")

    states = messages.get("/imp/state", [])
    commands = messages.get("/imp/command", [])
    controls = messages.get("/imp/control", [])
    steps = len(rows)
    if summary["last_completed_tick"] != steps - 1:
        fail(f"summary last_completed_tick {summary['last_completed_tick']}, trace has {steps} rows")
    if len(states) != steps + 1 or len(commands) != steps:
        fail(f"{len(states)} states and {len(commands)} commands for {steps} ticks")
    counts = summary_section.statistics.channel_message_counts
    for channel_id, channel in summary_section.channels.items():
        if counts.get(channel_id, 0) != len(messages.get(channel.topic, [])):
            fail(f"{channel.topic}: statistics say {counts.get(channel_id)}")
    dt_ns = round(summary["dt_s"] * 1e9)

    for k, row in enumerate(rows):
        message, state = states[k]
        if state.tick != k or int(row["tick"]) != k or message.sequence != k % 2**32:
            fail(f"state {k}: tick {state.tick}, sequence {message.sequence}")
        if state.flags != 0 or state.schema_version != schema_version:
            fail(f"state {k}: flags {state.flags}, schema {state.schema_version}")
        for field in STATE_FIELDS:
            if not same_f64(getattr(state, field), row[field]):
                fail(f"tick {k} {field}: recorded {getattr(state, field)!r}, trace {row[field]}")
        message, command = commands[k]
        if command.tick != k or not same_f64(command.command, row["command"]):
            fail(f"command {k}: recorded {command.command!r} (tick {command.tick}), trace {row['command']}")
        if mode == "multi_process":
            if states[k][0].log_time != state.published_ns or message.log_time != command.published_ns:
                fail(f"tick {k}: log_time is not the publish time")
        elif states[k][0].log_time != k * dt_ns or message.log_time != k * dt_ns:
            fail(f"tick {k}: in-process log_time is not k*dt")
    final = states[steps][1]
    if final.tick != steps or final.flags != 1:
        fail(f"final state: tick {final.tick}, flags {final.flags}")
    print(f"trace: {steps} ticks, every state and command value equal to trace.csv")

    if mode == "multi_process":
        kinds = [decoded.kind for _, decoded in controls]
        if kinds.count(1) != 1 or kinds[-1] != 2 or kinds.count(2) != 1:
            fail(f"control kinds {sorted(set(kinds))}: need one Start and one Stop last")
        start = next(decoded for _, decoded in controls if decoded.kind == 1)
        if start.steps != steps or not same_f64(start.dt_s, repr(summary["dt_s"])):
            fail(f"Start: steps {start.steps}, dt_s {start.dt_s}")
        hellos = messages.get("/imp/hello", [])
        verdicts = messages.get("/imp/verdict", [])
        admitted = {decoded.nonce for _, decoded in verdicts if decoded.accepted == 1}
        roles = {decoded.role for _, decoded in hellos if decoded.nonce in admitted}
        if roles != {1, 2}:
            fail(f"admitted roles {roles}")
        print(f"control: {len(controls)} samples (Start, {kinds.count(3)} heartbeats, Stop); "
              f"{len(hellos)} hellos, {len(verdicts)} verdicts")
    print(f"OK: {sum(len(m) for m in messages.values())} messages decoded through the embedded schema")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__)
        sys.exit(2)
    main(sys.argv[1], int(sys.argv[2]))
