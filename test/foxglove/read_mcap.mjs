#!/usr/bin/env node
// Read an MCAP file the way Foxglove does and print one JSON object on stdout.
//
//   node test/foxglove/read_mcap.mjs [--no-per-topic] FILE.mcap
//
// The readers are Foxglove's own: @mcap/core's McapIndexedReader (footer,
// summary, chunk indexes, message indexes -- what Foxglove opens a local file
// with) and McapStreamReader (a plain pass over every record), chunks
// decompressed by @foxglove/wasm-zstd and @foxglove/wasm-lz4 exactly as
// @mcap/support's loadDecompressHandlers wires them for Foxglove, schemas parsed
// by @foxglove/rosmsg (parse(text, { ros2: true })) and CDR decoded by
// @foxglove/rosmsg2-serialization's MessageReader, as Foxglove's parseChannel
// does for a `cdr` channel with a `ros2msg` schema. Decoded messages are also
// re-encoded with MessageWriter and compared with the recorded bytes.
//
// The JSON holds the header, footer, statistics, chunk indexes, schemas (parsed
// or the parse error), channels (metadata keys, offered_qos_profiles), metadata
// and attachments, then per topic: message count, first/last log time (bigint
// as a string), the first and last decoded message, decode errors, trailing
// bytes after the decoded message, and re-encoding mismatches; the same counts
// read backwards and topic by topic; a seek to the middle message's time (the
// messages at that time, and per topic the latest one before it, as Foxglove
// backfills); and the counts of a plain streaming pass. Arrays longer than 16 are summarised as their type,
// length and first 8 values, plus for uint8 data the byte sum and sha256.
//
// Exit status: 0 when the JSON was printed (problems are reported inside it,
// per schema and per topic, so one bad topic does not hide the others), 2 on a
// usage error, 1 when the file cannot be opened as an indexed MCAP at all (the
// JSON then has `fatal`, and the streaming pass is still reported).

import { createHash } from "node:crypto";
import { readFileSync } from "node:fs";
import { open } from "node:fs/promises";

import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader, MessageWriter } from "@foxglove/rosmsg2-serialization";
import zstd from "@foxglove/wasm-zstd";
import lz4 from "@foxglove/wasm-lz4";

/** The installed version of a package (its package.json is not always exported). */
const versionOf = (name) =>
  JSON.parse(readFileSync(new URL(`./node_modules/${name}/package.json`, import.meta.url), "utf8")).version;

/** Typed arrays and plain arrays longer than this are summarised. */
const FULL_ARRAY = 16;
/** Values shown at the start of a summarised array. */
const HEAD = 8;
/** Decode errors kept per topic (all are counted). */
const ERRORS_KEPT = 5;

// --- decompression: @mcap/support's loadDecompressHandlers, without bz2 --------

async function loadDecompressHandlers() {
  await Promise.all([zstd.isLoaded, lz4.isLoaded]);
  return {
    zstd: (buffer, decompressedSize) => new Uint8Array(zstd.decompress(buffer, Number(decompressedSize))),
    lz4: (buffer, decompressedSize) => new Uint8Array(lz4(buffer, Number(decompressedSize))),
  };
}

/** An IReadable over a local file: random-access reads, as Foxglove's FileReadable. */
class FileReadable {
  #handle;
  #size;
  reads = 0;
  bytesRead = 0n;

  constructor(handle, size) {
    this.#handle = handle;
    this.#size = size;
  }

  async size() {
    return this.#size;
  }

  async read(offset, length) {
    if (offset + length > this.#size) {
      throw new Error(`read of ${length} bytes at ${offset} is past the end of the file (${this.#size} bytes)`);
    }
    const buffer = new Uint8Array(Number(length));
    let done = 0;
    while (done < buffer.byteLength) {
      const { bytesRead } = await this.#handle.read(buffer, done, buffer.byteLength - done, Number(offset) + done);
      if (bytesRead === 0) {
        throw new Error(`unexpected end of file at ${Number(offset) + done}`);
      }
      done += bytesRead;
    }
    this.reads += 1;
    this.bytesRead += length;
    return buffer;
  }
}

// --- JSON-safe summaries of decoded values ------------------------------------

function scalar(value) {
  if (typeof value === "bigint") return value.toString();
  if (typeof value === "number" && !Number.isFinite(value)) return String(value);
  return value;
}

function summarise(value) {
  if (ArrayBuffer.isView(value) && !(value instanceof DataView)) {
    const values = Array.from(value, scalar);
    if (values.length <= FULL_ARRAY) return values;
    const out = { type: value.constructor.name, length: values.length, head: values.slice(0, HEAD) };
    if (value instanceof Uint8Array) {
      let sum = 0;
      for (let i = 0; i < value.length; i++) sum += value[i];
      out.sum = sum;
      out.sha256 = createHash("sha256").update(value).digest("hex");
    }
    return out;
  }
  if (Array.isArray(value)) {
    if (value.length <= FULL_ARRAY) return value.map(summarise);
    return { type: "Array", length: value.length, head: value.slice(0, HEAD).map(summarise) };
  }
  if (value !== null && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([key, item]) => [key, summarise(item)]));
  }
  return scalar(value);
}

/** Seconds per phase, for the report. */
const timings = {};
let phaseStart = performance.now();
function phase(name) {
  const now = performance.now();
  timings[name] = Number(((now - phaseStart) / 1000).toFixed(3));
  phaseStart = now;
}

const errorText = (error) => (error instanceof Error ? `${error.name}: ${error.message}` : String(error));

/** Index of the first differing byte, or -1. */
function firstDifference(a, b) {
  const n = Math.min(a.byteLength, b.byteLength);
  for (let i = 0; i < n; i++) if (a[i] !== b[i]) return i;
  return a.byteLength === b.byteLength ? -1 : n;
}

// --- per-channel decoding, as Foxglove's parseChannel for cdr + ros2msg --------

function channelDecoder(channel, schema) {
  if (channel.messageEncoding !== "cdr") {
    throw new Error(`message encoding ${JSON.stringify(channel.messageEncoding)} is not cdr`);
  }
  if (schema === undefined) throw new Error(`channel ${channel.id} has no schema (id ${channel.schemaId})`);
  if (schema.encoding !== "ros2msg") {
    throw new Error(`schema encoding ${JSON.stringify(schema.encoding)} is not ros2msg`);
  }
  const text = new TextDecoder("utf-8", { fatal: true }).decode(schema.data);
  const definitions = parse(text, { ros2: true });
  return {
    definitions,
    reader: new MessageReader(definitions),
    writer: new MessageWriter(definitions),
  };
}

function newTopic() {
  return {
    count: 0,
    first_log_time: null,
    last_log_time: null,
    decoded: 0,
    first: null,
    last: null,
    decode_errors: 0,
    errors: [],
    payload_bytes: { min: null, max: null },
    trailing_bytes: {},
    reader_reported_trailing: 0,
    trailing_not_padding: 0,
    reencoded_equal: 0,
    reencode_mismatches: [],
  };
}

function decodeInto(topic, decoder, message) {
  topic.count += 1;
  const logTime = message.logTime.toString();
  if (topic.first_log_time === null) topic.first_log_time = logTime;
  topic.last_log_time = logTime;
  const size = message.data.byteLength;
  topic.payload_bytes.min = topic.payload_bytes.min === null ? size : Math.min(topic.payload_bytes.min, size);
  topic.payload_bytes.max = topic.payload_bytes.max === null ? size : Math.max(topic.payload_bytes.max, size);
  const fail = (stage, error) => {
    topic.decode_errors += 1;
    if (topic.errors.length < ERRORS_KEPT) {
      topic.errors.push({ stage, log_time: logTime, sequence: message.sequence, error: errorText(error) });
    }
  };
  if (decoder.error !== undefined) {
    fail("schema", decoder.error);
    return;
  }
  let decoded;
  try {
    decoded = decoder.reader.readMessage(message.data);
  } catch (error) {
    fail("decode", error);
    return;
  }
  topic.decoded += 1;
  // Bytes after the decoded message: CDR final padding (Fast DDS pads a payload to
  // 4 bytes) when they are zeros and fewer than 4; anything else means the schema
  // did not describe the whole payload.
  const trailing = size - decoder.reader.lastReadByteLength();
  topic.trailing_bytes[trailing] = (topic.trailing_bytes[trailing] ?? 0) + 1;
  if (decoder.reader.lastReadHadTrailingBytes()) topic.reader_reported_trailing += 1;
  if (trailing >= 4 || message.data.subarray(size - trailing).some((byte) => byte !== 0)) {
    topic.trailing_not_padding += 1;
  }
  if (topic.first === null) topic.first = { log_time: logTime, message: summarise(decoded) };
  topic.last = { log_time: logTime, message: decoded }; // summarised once, at the end
  try {
    const again = decoder.writer.writeMessage(decoded);
    const recorded = message.data.subarray(0, size - trailing);
    const at = firstDifference(again, recorded);
    if (at === -1) {
      topic.reencoded_equal += 1;
    } else if (topic.reencode_mismatches.length < ERRORS_KEPT) {
      topic.reencode_mismatches.push({ log_time: logTime, offset: at, written: again.byteLength, recorded: recorded.byteLength });
    }
  } catch (error) {
    if (topic.reencode_mismatches.length < ERRORS_KEPT) {
      topic.reencode_mismatches.push({ log_time: logTime, error: errorText(error) });
    }
  }
}

// --- the two passes -----------------------------------------------------------

async function indexedPass(readable, decompressHandlers, out, perTopic) {
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  out.header = { profile: reader.header.profile, library: reader.header.library };
  out.data_section_crc = reader.dataSectionCrc ?? null;
  out.footer = {
    summary_start: reader.footer.summaryStart.toString(),
    summary_offset_start: reader.footer.summaryOffsetStart.toString(),
    summary_crc: reader.footer.summaryCrc,
  };
  out.summary_offsets = [...reader.summaryOffsetsByOpcode.keys()].sort((a, b) => a - b);
  const stats = reader.statistics;
  out.statistics = stats === undefined ? null : {
    message_count: stats.messageCount.toString(),
    schema_count: stats.schemaCount,
    channel_count: stats.channelCount,
    attachment_count: stats.attachmentCount,
    metadata_count: stats.metadataCount,
    chunk_count: stats.chunkCount,
    message_start_time: stats.messageStartTime.toString(),
    message_end_time: stats.messageEndTime.toString(),
    channel_message_counts: Object.fromEntries(
      [...stats.channelMessageCounts].map(([id, count]) => [reader.channelsById.get(id)?.topic ?? `#${id}`, count.toString()]),
    ),
  };
  const compressions = {};
  for (const index of reader.chunkIndexes) {
    compressions[index.compression] = (compressions[index.compression] ?? 0) + 1;
  }
  out.chunk_indexes = { count: reader.chunkIndexes.length, compressions };

  out.schemas = [];
  const parsedSchemas = new Map();
  for (const schema of [...reader.schemasById.values()].sort((a, b) => a.id - b.id)) {
    const entry = { id: schema.id, name: schema.name, encoding: schema.encoding, bytes: schema.data.byteLength };
    try {
      const definitions = parse(new TextDecoder("utf-8", { fatal: true }).decode(schema.data), { ros2: true });
      entry.parsed = true;
      entry.types = definitions.map((definition) => definition.name ?? "");
      entry.root_fields = definitions[0]?.definitions.filter((field) => !field.isConstant).map((field) => field.name) ?? [];
    } catch (error) {
      entry.parsed = false;
      entry.error = errorText(error);
    }
    parsedSchemas.set(schema.id, entry);
    out.schemas.push(entry);
  }

  out.channels = [];
  const decoders = new Map();
  for (const channel of [...reader.channelsById.values()].sort((a, b) => a.id - b.id)) {
    const schema = reader.schemasById.get(channel.schemaId);
    out.channels.push({
      id: channel.id,
      topic: channel.topic,
      schema_name: schema?.name ?? null,
      message_encoding: channel.messageEncoding,
      metadata_keys: [...channel.metadata.keys()].sort(),
      offered_qos_profiles: channel.metadata.get("offered_qos_profiles") ?? null,
      topic_type_hash: channel.metadata.get("topic_type_hash") ?? null,
    });
    try {
      decoders.set(channel.id, channelDecoder(channel, schema));
    } catch (error) {
      decoders.set(channel.id, { error });
    }
  }

  out.metadata = [];
  for await (const record of reader.readMetadata()) {
    out.metadata.push({ name: record.name, keys: [...record.metadata.keys()].sort() });
  }
  out.attachments = [];
  for await (const record of reader.readAttachments()) {
    out.attachments.push({ name: record.name, media_type: record.mediaType, bytes: record.data.byteLength, log_time: record.logTime.toString() });
  }

  phase("indexed_summary");

  // Forward through every message, in log-time order, via the chunk and message indexes.
  const topics = {};
  for (const channel of reader.channelsById.values()) topics[channel.topic] = newTopic();
  let total = 0;
  let previous = -1n;
  let outOfOrder = 0;
  const logTimes = []; // [log time, topic] of every message, for the seek check
  try {
    for await (const message of reader.readMessages()) {
      total += 1;
      if (message.logTime < previous) outOfOrder += 1;
      previous = message.logTime;
      const channel = reader.channelsById.get(message.channelId);
      const name = channel?.topic ?? `#${message.channelId}`;
      topics[name] ??= newTopic();
      logTimes.push([message.logTime, name]);
      decodeInto(topics[name], decoders.get(message.channelId) ?? { error: new Error(`no channel ${message.channelId}`) }, message);
    }
  } catch (error) {
    out.indexed_error = errorText(error);
  }
  for (const topic of Object.values(topics)) {
    if (topic.last !== null) topic.last.message = summarise(topic.last.message);
  }
  out.indexed = { total, out_of_order: outOfOrder, topics };
  phase("indexed_forward_decode");

  // Backwards, as Foxglove reads for backfill (the last message of each topic before a time).
  const reverse = {};
  let reverseTotal = 0;
  try {
    for await (const message of reader.readMessages({ reverse: true })) {
      reverseTotal += 1;
      const name = reader.channelsById.get(message.channelId)?.topic ?? `#${message.channelId}`;
      reverse[name] = (reverse[name] ?? 0) + 1;
    }
  } catch (error) {
    out.reverse_error = errorText(error);
  }
  out.reverse = { total: reverseTotal, topics: reverse };
  phase("indexed_reverse");

  // Seeking to the middle message's time as Foxglove does: the messages at that
  // time (startTime = endTime), and per topic the backfill, the latest message at
  // or before it (reverse, endTime). Expected values come from the forward pass.
  if (logTimes.length > 0) {
    const time = logTimes[Math.floor(logTimes.length / 2)][0];
    const seek = { time: time.toString(), at_time: 0, expected_at_time: 0, backfill: {} };
    const expected = {};
    for (const [logTime, name] of logTimes) {
      if (logTime === time) seek.expected_at_time += 1;
      if (logTime <= time) expected[name] = logTime.toString();
    }
    try {
      for await (const message of reader.readMessages({ startTime: time, endTime: time })) {
        if (message.logTime === time) seek.at_time += 1;
        else seek.at_time_outside = (seek.at_time_outside ?? 0) + 1;
      }
      for (const channel of reader.channelsById.values()) {
        let got = null;
        for await (const message of reader.readMessages({ topics: [channel.topic], endTime: time, reverse: true })) {
          got = message.logTime.toString();
          break;
        }
        seek.backfill[channel.topic] = { got, expected: expected[channel.topic] ?? null };
      }
    } catch (error) {
      seek.error = errorText(error);
    }
    out.seek = seek;
  }
  phase("indexed_seek");

  // Per topic, through the message indexes of that channel only (as a panel
  // subscribes). One pass over the file per topic: --no-per-topic skips it.
  out.per_topic_reads = perTopic ? {} : null;
  for (const channel of perTopic ? reader.channelsById.values() : []) {
    let count = 0;
    try {
      for await (const message of reader.readMessages({ topics: [channel.topic] })) {
        if (message.channelId === channel.id) count += 1;
      }
      out.per_topic_reads[channel.topic] = count;
    } catch (error) {
      out.per_topic_reads[channel.topic] = errorText(error);
    }
  }
  phase("indexed_per_topic");
}

async function streamingPass(handle, decompressHandlers) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  const channels = new Map();
  const records = {};
  const topics = {};
  let total = 0;
  const result = { total: 0, topics, records, done: false };
  try {
    const buffer = new Uint8Array(1 << 16);
    for (let position = 0; ; ) {
      const { bytesRead } = await handle.read(buffer, 0, buffer.byteLength, position);
      if (bytesRead === 0) break;
      position += bytesRead;
      reader.append(buffer.slice(0, bytesRead));
      for (let record; (record = reader.nextRecord()); ) {
        records[record.type] = (records[record.type] ?? 0) + 1;
        if (record.type === "Channel") channels.set(record.id, record.topic);
        if (record.type === "Message") {
          total += 1;
          const name = channels.get(record.channelId) ?? `#${record.channelId}`;
          topics[name] = (topics[name] ?? 0) + 1;
        }
      }
    }
    result.done = reader.done();
    result.bytes_remaining = reader.bytesRemaining();
  } catch (error) {
    result.error = errorText(error);
  }
  result.total = total;
  return result;
}

async function main() {
  const args = process.argv.slice(2);
  const perTopic = !args.includes("--no-per-topic");
  const files = args.filter((arg) => arg !== "--no-per-topic");
  if (files.length !== 1 || files[0].startsWith("-")) {
    process.stderr.write("usage: node read_mcap.mjs [--no-per-topic] FILE.mcap\n");
    process.exit(2);
  }
  const [file] = files;
  const started = performance.now();
  let handle;
  try {
    handle = await open(file, "r");
  } catch (error) {
    process.stderr.write(`error: ${error.message}\n`);
    process.exit(1);
  }
  const { size } = await handle.stat();
  const decompressHandlers = await loadDecompressHandlers();
  phase("load");
  const out = {
    file,
    bytes: size,
    readers: Object.fromEntries(
      ["@mcap/core", "@foxglove/rosmsg", "@foxglove/rosmsg2-serialization", "@foxglove/cdr", "@foxglove/wasm-zstd", "@foxglove/wasm-lz4"]
        .map((name) => [name, versionOf(name)]),
    ),
    node: process.version,
  };
  let status = 0;
  try {
    const readable = new FileReadable(handle, BigInt(size));
    try {
      await indexedPass(readable, decompressHandlers, out, perTopic);
    } finally {
      out.indexed_file_reads = { reads: readable.reads, bytes: readable.bytesRead.toString() };
    }
  } catch (error) {
    out.fatal = errorText(error);
    status = 1;
  }
  out.streaming = await streamingPass(handle, decompressHandlers);
  phase("streaming");
  await handle.close();
  out.seconds = Number(((performance.now() - started) / 1000).toFixed(3));
  out.timings = timings;
  process.stdout.write(`${JSON.stringify(out, null, 1)}\n`);
  process.exitCode = status;
}

await main();
