// Read dpctl's MCAP logs with Foxglove's TypeScript reader (@mcap/core), CRCs validated.
//
//   npm install --prefix DIR @mcap/core@2 @foxglove/wasm-zstd
//   MCAP_TS_DIR=DIR node tests/mcap_ts/read_mcap.mjs LOG.mcap...
//
// For each log: the stream reader (every record, chunk and data-section CRCs) and the indexed
// reader (summary, chunk indexes, CRCs) must agree; prints one JSON line per log with the
// message count per topic, and exits 1 on the first log either reader rejects.
import { createRequire } from "node:module";
import { readFileSync } from "node:fs";
import { join } from "node:path";

// the packages live where npm installed them (MCAP_TS_DIR), not beside this script
const require = createRequire(join(process.env.MCAP_TS_DIR ?? process.cwd(), "package.json"));
const { McapStreamReader, McapIndexedReader } = require("@mcap/core");
const zstd = require("@foxglove/wasm-zstd");

await zstd.isLoaded;
const decompressHandlers = {
  zstd: (buffer, decompressedSize) => zstd.decompress(buffer, Number(decompressedSize)),
};

function streamCounts(bytes) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(bytes);
  const channels = new Map();
  const counts = {};
  let footer = false;
  for (let rec; (rec = reader.nextRecord()); ) {
    if (rec.type === "Channel") channels.set(rec.id, rec.topic);
    if (rec.type === "Message") {
      const topic = channels.get(rec.channelId);
      counts[topic] = (counts[topic] ?? 0) + 1;
    }
    if (rec.type === "Footer") footer = true;
  }
  if (!footer || !reader.done()) throw new Error("the stream reader found no footer");
  return counts;
}

async function indexedCounts(bytes) {
  const readable = {
    size: async () => BigInt(bytes.byteLength),
    read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  const counts = {};
  for await (const msg of reader.readMessages({ validateCrcs: true })) {
    const topic = reader.channelsById.get(msg.channelId).topic;
    counts[topic] = (counts[topic] ?? 0) + 1;
  }
  const stats = reader.statistics;
  for (const [id, n] of stats.channelMessageCounts) {
    const topic = reader.channelsById.get(id).topic;
    if (BigInt(counts[topic] ?? 0) !== n) throw new Error(`summary counts ${n} on ${topic}`);
  }
  return { counts, attachments: reader.attachmentIndexes.length, metadata: reader.metadataIndexes.map((m) => m.name) };
}

let status = 0;
for (const path of process.argv.slice(2)) {
  try {
    const bytes = new Uint8Array(readFileSync(path));
    const stream = streamCounts(bytes);
    const indexed = await indexedCounts(bytes);
    if (JSON.stringify(stream) !== JSON.stringify(indexed.counts)) {
      throw new Error(`readers disagree: ${JSON.stringify(stream)} vs ${JSON.stringify(indexed.counts)}`);
    }
    console.log(JSON.stringify({ path, counts: stream, attachments: indexed.attachments, metadata: indexed.metadata }));
  } catch (err) {
    console.error(`${path}: ${err.message}`);
    status = 1;
    break;
  }
}
process.exit(status);
