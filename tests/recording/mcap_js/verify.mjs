// Reads an MCAP file with the TypeScript implementation (@mcap/core), checking every CRC,
// and prints what it found as JSON: {"messages": N, "topics": {topic: count}, "metadata": [...]}.
// Two passes: the indexed reader (summary, chunk indexes, chunk CRCs) and the stream reader
// (every record in file order, data-section CRC).
import { readFile, open } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";

const path = process.argv[2];
const decompressHandlers = await loadDecompressHandlers();

const handle = await open(path, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await handle.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const topics = {};
let messages = 0;
for await (const msg of indexed.readMessages({ validateCrcs: true })) {
  const topic = indexed.channelsById.get(msg.channelId).topic;
  topics[topic] = (topics[topic] ?? 0) + 1;
  messages += 1;
  JSON.parse(new TextDecoder().decode(msg.data)); // every message is JSON
}
const metadata = [];
for await (const m of indexed.readMetadata()) metadata.push(m.name);
await handle.close();

const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
stream.append(await readFile(path));
let streamMessages = 0;
let record;
let sawFooter = false;
while ((record = stream.nextRecord())) {
  if (record.type === "Message") streamMessages += 1;
  if (record.type === "Footer") sawFooter = true;
}
console.log(JSON.stringify({ messages, streamMessages, sawFooter, topics, metadata,
  library: indexed.header.library }));
