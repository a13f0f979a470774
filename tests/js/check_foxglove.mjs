// Opens every exported MCAP file the way the Foxglove app does: @mcap/core's McapIndexedReader
// (summary, chunk indexes, seek by time, CRCs checked) and, independently, its McapStreamReader
// over the whole file (the path for non-seekable sources). For every channel it checks what
// Foxglove needs to plot it: `json` messages with a `jsonschema` schema whose JSON Schema
// parses, and messages that parse as JSON objects matching it (numeric `value`). Message
// counts must equal the Statistics record, and time order must hold per channel.
// Usage: node check_foxglove.mjs DIR_OR_FILE...   (exit 1 on the first problem, naming it)
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";
import { open, readFile, readdir, stat } from "node:fs/promises";
import { join } from "node:path";

const decompressHandlers = {
  zstd: (data, size) => decompress(data, new Uint8Array(Number(size))),
};

async function mcapFiles(path) {
  const s = await stat(path);
  if (!s.isDirectory()) return path.endsWith(".mcap") ? [path] : [];
  const out = [];
  for (const e of (await readdir(path)).sort()) out.push(...(await mcapFiles(join(path, e))));
  return out;
}

function fail(file, what) {
  console.error(`${file}: ${what}`);
  process.exit(1);
}

function checkSchema(file, channel, schema) {
  if (channel.messageEncoding !== "json") fail(file, `channel ${channel.topic}: message encoding ${channel.messageEncoding}, expected json`);
  if (!schema) fail(file, `channel ${channel.topic}: no schema (Foxglove needs one for JSON channels)`);
  if (schema.encoding !== "jsonschema") fail(file, `schema ${schema.name}: encoding ${schema.encoding}, expected jsonschema`);
  let js;
  try {
    js = JSON.parse(new TextDecoder().decode(schema.data));
  } catch (e) {
    fail(file, `schema ${schema.name}: not JSON (${e.message})`);
  }
  if (js.type !== "object" || js.properties?.value?.type !== "number") fail(file, `schema ${schema.name}: expected an object with a numeric "value"`);
  for (const key of ["unit", "quantity"]) {
    if (!channel.metadata.get(key)) fail(file, `channel ${channel.topic}: metadata "${key}" missing`);
  }
}

function checkMessage(file, topic, msg) {
  let v;
  try {
    v = JSON.parse(new TextDecoder().decode(msg.data));
  } catch (e) {
    fail(file, `${topic} at log time ${msg.logTime}: message is not JSON (${e.message})`);
  }
  if (typeof v !== "object" || v === null || typeof v.value !== "number" || !Number.isFinite(v.value)) {
    fail(file, `${topic} at log time ${msg.logTime}: expected {"value": <finite number>}`);
  }
}

async function checkIndexed(file) {
  const handle = await open(file, "r");
  const size = BigInt((await handle.stat()).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      await handle.read(buf, 0, Number(length), Number(offset));
      return buf;
    },
  };
  try {
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    if (!reader.statistics) fail(file, "no Statistics record in the summary");
    if (reader.chunkIndexes.length === 0) fail(file, "no chunk indexes (Foxglove could not seek)");
    for (const ch of reader.channelsById.values()) checkSchema(file, ch, reader.schemasById.get(ch.schemaId));
    const counts = new Map();
    const last = new Map();
    let n = 0n;
    for await (const msg of reader.readMessages({ validateCrcs: true })) {
      const ch = reader.channelsById.get(msg.channelId);
      if (!ch) fail(file, `message on unknown channel ${msg.channelId}`);
      if (msg.logTime < (last.get(msg.channelId) ?? 0n)) fail(file, `${ch.topic}: log times go backwards`);
      last.set(msg.channelId, msg.logTime);
      counts.set(msg.channelId, (counts.get(msg.channelId) ?? 0n) + 1n);
      checkMessage(file, ch.topic, msg);
      n += 1n;
    }
    if (n !== reader.statistics.messageCount) fail(file, `read ${n} messages, Statistics says ${reader.statistics.messageCount}`);
    for (const [id, c] of reader.statistics.channelMessageCounts) {
      if ((counts.get(id) ?? 0n) !== c) fail(file, `channel ${id}: read ${counts.get(id) ?? 0n}, Statistics says ${c}`);
    }
    // A time-range query, as the Foxglove timeline makes when scrubbing.
    const mid = (reader.statistics.messageStartTime + reader.statistics.messageEndTime) / 2n;
    let m = 0;
    for await (const msg of reader.readMessages({ startTime: mid, endTime: mid + 1_000_000_000n })) {
      if (msg.logTime < mid || msg.logTime > mid + 1_000_000_000n) fail(file, "time-range query returned a message outside the range");
      m += 1;
    }
    if (m === 0) fail(file, "a 1 s time-range query in the middle returned no messages");
    let meta = 0;
    for await (const _ of reader.readMetadata({ name: "drilltwin.run" })) meta += 1;
    if (meta !== 1) fail(file, `expected one "drilltwin.run" metadata record, found ${meta}`);
    return { messages: n, channels: reader.channelsById.size };
  } finally {
    await handle.close();
  }
}

async function checkStreamed(file, expected) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(new Uint8Array(await readFile(file)));
  let n = 0n;
  let footer = false;
  for (let rec; (rec = reader.nextRecord()); ) {
    if (rec.type === "Message") n += 1n;
    if (rec.type === "Footer") footer = true;
  }
  if (!reader.done() || !footer) fail(file, "stream reader did not reach the footer");
  if (n !== expected) fail(file, `stream reader read ${n} messages, indexed reader ${expected}`);
}

const files = (await Promise.all(process.argv.slice(2).map(mcapFiles))).flat();
if (files.length === 0) fail(process.argv.slice(2).join(" ") || "(no arguments)", "no .mcap files found");
let total = 0n;
for (const f of files) {
  try {
    const { messages, channels } = await checkIndexed(f);
    await checkStreamed(f, messages);
    total += messages;
    if (channels === 0) fail(f, "no channels");
  } catch (e) {
    fail(f, e.message);
  }
}
console.log(`foxglove reader check: ${files.length} files, ${total} messages: ok`);
