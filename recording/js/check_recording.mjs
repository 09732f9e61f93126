// Independent check of a run's run.mcap, read the way Foxglove reads it: the `@mcap/core`
// stream reader for the records, `protobufjs` with its descriptor extension to build the
// message types from the FileDescriptorSet embedded in each schema record. No code of this
// project is used. Checks:
//   * the footer is there, the `run` metadata names the schema version, every channel is
//     protobuf with a protobuf schema;
//   * one state per tick plus the final one, one command per tick;
//   * every trace.csv value equals the decoded state or command of its tick (Object.is: NaN
//     equals NaN, -0 differs from +0; a JS number cannot show a NaN's payload);
//   * the `summary` metadata record equals summary.json.
// Prints one line per check group and exits non-zero on the first mismatch.
// Usage: node check_recording.mjs RUN_DIR SCHEMA_VERSION
import { readFileSync } from "node:fs";
import { join } from "node:path";
import { McapStreamReader } from "@mcap/core";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";

const STATE_FIELDS = ["t_s", "reference", "velocity", "pressure", "valve_area", "disturbance",
  "position", "shaft_torque_nm", "hydraulic_power_w", "pump_efficiency"];

function fail(message) {
  console.log(`FAIL: ${message}`);
  process.exit(1);
}

/** `text` is Rust's shortest round-trip form of an f64 (NaN, inf, -inf included). */
function parseF64(text) {
  switch (text) {
    case "NaN": return NaN;
    case "inf": return Infinity;
    case "-inf": return -Infinity;
    default: return Number(text);
  }
}

function main(runDir, schemaVersion) {
  const reader = new McapStreamReader({ validateCrcs: true });
  reader.append(readFileSync(join(runDir, "run.mcap")));
  const types = new Map(); // schema id -> protobufjs Type
  const topics = new Map(); // channel id -> topic
  const messages = new Map(); // topic -> decoded messages
  const metadata = new Map();
  let footer = false;
  for (let record; (record = reader.nextRecord()) !== undefined;) {
    switch (record.type) {
      case "Schema": {
        if (record.encoding !== "protobuf") fail(`schema ${record.name} is ${record.encoding}`);
        const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(record.data));
        types.set(record.id, root.lookupType(record.name));
        break;
      }
      case "Channel":
        if (record.messageEncoding !== "protobuf") fail(`${record.topic} is ${record.messageEncoding}`);
        if (!types.has(record.schemaId)) fail(`${record.topic}: no schema ${record.schemaId}`);
        topics.set(record.id, { topic: record.topic, type: types.get(record.schemaId) });
        break;
      case "Message": {
        const channel = topics.get(record.channelId);
        if (channel === undefined) fail(`a message on unknown channel ${record.channelId}`);
        const decoded = channel.type.toObject(channel.type.decode(record.data), { longs: String });
        if (!messages.has(channel.topic)) messages.set(channel.topic, []);
        messages.get(channel.topic).push({ logTime: record.logTime, decoded });
        break;
      }
      case "Metadata":
        metadata.set(record.name, record.metadata);
        break;
      case "Footer":
        footer = true;
        break;
    }
  }
  if (!reader.done() || !footer) fail("no footer (recording not finished)");

  const run = metadata.get("run");
  if (run === undefined) fail("no run metadata");
  if (Number(run.get("schema_version")) !== schemaVersion) fail(`schema version ${run.get("schema_version")}`);
  const mode = run.get("mode");
  console.log(`metadata: mode ${mode}, schema v${run.get("schema_version")}, ${topics.size} protobuf channels`);

  const summaryText = readFileSync(join(runDir, "summary.json"), "utf8");
  const recordedSummary = metadata.get("summary")?.get("summary_json");
  if (recordedSummary === undefined
    || JSON.stringify(JSON.parse(recordedSummary)) !== JSON.stringify(JSON.parse(summaryText))) {
    fail("the recording's summary record differs from summary.json");
  }

  const lines = readFileSync(join(runDir, "trace.csv"), "utf8").trimEnd().split("\n");
  const header = lines[0].split(",");
  const rows = lines.slice(1).map((line) => {
    const cells = line.split(",");
    return Object.fromEntries(header.map((name, i) => [name, cells[i]]));
  });
  const states = messages.get("/imp/state") ?? [];
  const commands = messages.get("/imp/command") ?? [];
  const steps = rows.length;
  if (states.length !== steps + 1 || commands.length !== steps) {
    fail(`${states.length} states and ${commands.length} commands for ${steps} ticks`);
  }
  rows.forEach((row, k) => {
    const state = states[k].decoded;
    if (state.tick !== String(k) || row.tick !== String(k)) fail(`state ${k}: tick ${state.tick}`);
    for (const field of STATE_FIELDS) {
      if (!Object.is(state[field], parseF64(row[field]))) {
        fail(`tick ${k} ${field}: recorded ${state[field]}, trace ${row[field]}`);
      }
    }
    const command = commands[k].decoded;
    if (command.tick !== String(k) || !Object.is(command.command, parseF64(row.command))) {
      fail(`command ${k}: recorded ${command.command} (tick ${command.tick}), trace ${row.command}`);
    }
    if (mode === "multi_process" && states[k].logTime !== BigInt(state.published_ns)) {
      fail(`tick ${k}: log_time ${states[k].logTime} is not the publish time ${state.published_ns}`);
    }
  });
  const final = states[steps].decoded;
  if (final.tick !== String(steps) || final.flags !== 1) fail(`final state: tick ${final.tick}, flags ${final.flags}`);
  console.log(`trace: ${steps} ticks, every state and command value equal to trace.csv`);
  const total = [...messages.values()].reduce((sum, list) => sum + list.length, 0);
  console.log(`OK: ${total} messages decoded through the embedded schema`);
}

if (process.argv.length !== 4) {
  console.log("Usage: node check_recording.mjs RUN_DIR SCHEMA_VERSION");
  process.exit(2);
}
main(process.argv[2], Number(process.argv[3]));
