#!/usr/bin/env node
// Independent MCAP check for qrbp's tests: reads FILE with the npm packages @mcap/core and
// @mcap/support (not the Python mcap library that wrote it), validates every CRC (chunks, data
// section, summary), parses every JSON message, and prints exactly one JSON object:
//   {"ok": true, "complete": bool, "message_count": n, "topics": {topic: n}, "schemas": {topic: name},
//    "attachments": [names], "metadata": [names], "indexed_message_count": n|null,
//    "statistics_message_count": n|null}
// "complete" is false for a file cut off mid-write (no footer); then only the linear stream read
// runs and reports what precedes the cut. Exit code 1 (and "ok": false, "error") on any failure.
"use strict";
const fs = require("node:fs");
const { McapStreamReader, McapIndexedReader } = require("@mcap/core");
const { loadDecompressHandlers } = require("@mcap/support");

function streamRead(buf, decompressHandlers) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(buf);
  const channels = new Map();
  const schemas = new Map();
  const out = { topics: {}, schemas: {}, attachments: [], metadata: [], message_count: 0 };
  let footer = false;
  const decoder = new TextDecoder("utf-8", { fatal: true });
  for (let rec; (rec = reader.nextRecord()); ) {
    switch (rec.type) {
      case "Schema":
        schemas.set(rec.id, rec);
        break;
      case "Channel":
        channels.set(rec.id, rec);
        break;
      case "Message": {
        const ch = channels.get(rec.channelId);
        if (!ch) throw new Error(`message on unknown channel ${rec.channelId}`);
        if (ch.messageEncoding === "json") JSON.parse(decoder.decode(rec.data));
        out.topics[ch.topic] = (out.topics[ch.topic] ?? 0) + 1;
        const sch = schemas.get(ch.schemaId);
        out.schemas[ch.topic] = sch ? sch.name : "";
        if (sch && sch.encoding === "jsonschema") JSON.parse(decoder.decode(sch.data));
        out.message_count += 1;
        break;
      }
      case "Attachment":
        out.attachments.push(rec.name);
        break;
      case "Metadata":
        out.metadata.push(rec.name);
        break;
      case "Footer":
        footer = true;
        break;
      default:
        break;
    }
  }
  out.complete = footer && reader.done();
  return out;
}

async function indexedCount(buf, decompressHandlers) {
  const readable = {
    size: async () => BigInt(buf.length),
    read: async (offset, size) => buf.subarray(Number(offset), Number(offset + size)),
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  let n = 0;
  for await (const _msg of reader.readMessages({ validateCrcs: true })) n += 1;
  const stats = reader.statistics ? Number(reader.statistics.messageCount) : null;
  return { n, stats };
}

async function main() {
  const file = process.argv[2];
  if (!file) throw new Error("usage: check_mcap.js FILE.mcap");
  const buf = new Uint8Array(fs.readFileSync(file));
  const decompressHandlers = await loadDecompressHandlers();
  const out = streamRead(buf, decompressHandlers);
  out.indexed_message_count = null;
  out.statistics_message_count = null;
  if (out.complete) {
    const { n, stats } = await indexedCount(buf, decompressHandlers);
    out.indexed_message_count = n;
    out.statistics_message_count = stats;
  }
  out.ok = true;
  process.stdout.write(JSON.stringify(out) + "\n");
}

main().catch((err) => {
  process.stdout.write(JSON.stringify({ ok: false, error: String(err && err.message) }) + "\n");
  process.exit(1);
});
