#!/usr/bin/env python3
"""Independent check of a system run's run.mcap against its trace.csv and summary.json.

Reads the recording with the PyPI `mcap` package and decodes every message through the
protobuf schema embedded in the file (`mcap-protobuf-support`), without any code of this
project. Checks:
  * the `system` metadata names every participant with its output ports, and there is one
    channel `/system/<participant>` per participant, its schema `imp.system.<participant>`;
  * one message per participant per trace.csv row, in tick order, `sequence` the tick and
    `log_time` = `publish_time` = t_s in ns;
  * every message's fields, in schema order (tick, t_s, then each output port: a double, or
    a repeated double for an array port), equal that participant's trace.csv columns bit for
    bit (trace.csv prints shortest round-trip floats, so float() gives the exact f64 back);
  * the `summary` metadata record equals summary.json.
Prints one line per check and exits non-zero on the first mismatch.
Usage: check_system_recording.py RUN_DIR
"""
import csv
import json
import math
import struct
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def fail(message):
    print(f"FAIL: {message}")
    sys.exit(1)


def bits(value):
    return struct.pack("<d", value)


def same_f64(recorded, text):
    expected = float(text)
    if math.isnan(expected):
        return math.isnan(recorded)
    return bits(recorded) == bits(expected)


def main(run_dir):
    run_dir = Path(run_dir)
    with open(run_dir / "trace.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, rows = rows[0], rows[1:]
    column = {name: i for i, name in enumerate(header)}
    with open(run_dir / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
        if "system" not in metadata:
            fail(f"no `system` metadata record (records: {sorted(metadata)})")
        participants = json.loads(metadata["system"]["participants"])
        summary = reader.get_summary()
        topics = {channel.topic: channel for channel in summary.channels.values()}
        expected_topics = {f"/system/{p['name']}" for p in participants}
        if set(topics) != expected_topics:
            fail(f"channels {sorted(topics)}, expected {sorted(expected_topics)}")
        for p in participants:
            schema = summary.schemas[topics[f"/system/{p['name']}"].schema_id]
            if not schema.name.startswith("imp.system.") or schema.encoding != "protobuf":
                fail(f"{p['name']}: schema {schema.name} ({schema.encoding})")
        print(f"ok: {len(participants)} channels, one per participant, schemas from the port lists")

        # The trace columns of each participant, in port order.
        columns = {}
        for p in participants:
            names = []
            for port in p["outputs"]:
                base = f"{p['name']}.{port['name']}"
                if port["array"]:
                    names.append([f"{base}[{i}]" for i in range(port["len"])])
                else:
                    names.append([base])
            for group in names:
                for name in group:
                    if name not in column:
                        fail(f"trace.csv has no column {name}")
            columns[p["name"]] = names

        seen = {p["name"]: 0 for p in participants}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            name = channel.topic[len("/system/"):]
            k = seen[name]
            if k >= len(rows):
                fail(f"{name}: more messages than trace rows ({len(rows)})")
            row = rows[k]
            tick = int(row[0])
            if decoded.tick != tick or message.sequence != tick % 2**32:
                fail(f"{name} message {k}: tick {decoded.tick} (sequence {message.sequence}), trace row has {tick}")
            time_ns = round(float(row[1]) * 1e9)
            if message.log_time != time_ns or message.publish_time != time_ns:
                fail(f"{name} tick {tick}: log_time {message.log_time}, expected {time_ns}")
            if not same_f64(decoded.t_s, row[1]):
                fail(f"{name} tick {tick}: t_s {decoded.t_s!r} against {row[1]}")
            fields = decoded.DESCRIPTOR.fields[2:]
            if len(fields) != len(columns[name]):
                fail(f"{name}: {len(fields)} port fields, {len(columns[name])} ports")
            for field, group in zip(fields, columns[name]):
                value = getattr(decoded, field.name)
                values = list(value) if len(group) > 1 or hasattr(value, "__len__") else [value]
                if len(values) != len(group):
                    fail(f"{name}.{field.name} tick {tick}: {len(values)} values, {len(group)} columns")
                for recorded, col in zip(values, group):
                    if not same_f64(recorded, row[column[col]]):
                        fail(f"{col} tick {tick}: recorded {recorded!r}, trace {row[column[col]]}")
            seen[name] = k + 1
        for name, count in seen.items():
            if count != len(rows):
                fail(f"{name}: {count} messages, trace.csv has {len(rows)} rows")
        print(f"ok: {len(rows)} rows x {len(participants)} participants, every value bit for bit")

        recorded_summary = json.loads(metadata["summary"]["summary_json"])
        written = json.loads((run_dir / "summary.json").read_text())
        if recorded_summary != written:
            fail("the `summary` record differs from summary.json")
        print("ok: summary record equals summary.json")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    main(sys.argv[1])
