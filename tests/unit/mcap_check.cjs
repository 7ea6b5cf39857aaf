// Independent check of an MCAP file with the official reader (@mcap/core):
//   node mcap_check.cjs NODE_PREFIX FILE.mcap TOPIC=COUNT ...
// NODE_PREFIX: the folder `npm install --prefix` put @mcap/core into. Reads the file through
// its summary (McapIndexedReader: footer, summary offsets, chunk indexes, CRCs), checks the
// statistics, counts the messages per channel against the expected counts, decodes one message
// of each channel as JSON and checks it against its schema's property names. Exit 0 when all hold.
const fs = require("fs");
const path = require("path");
const [prefix, file, ...expect] = process.argv.slice(2);
const { McapIndexedReader } = require(path.join(prefix, "node_modules", "@mcap", "core"));

async function main() {
  const fd = fs.openSync(file, "r");
  const size = BigInt(fs.fstatSync(fd).size);
  const readable = {
    size: async () => size,
    read: async (offset, len) => {
      const buf = Buffer.alloc(Number(len));
      fs.readSync(fd, buf, 0, Number(len), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
    },
  };
  const reader = await McapIndexedReader.Initialize({ readable });
  let fail = 0;
  const check = (ok, what) => { console.log(`${ok ? "ok" : "FAIL"}: ${what}`); if (!ok) fail++; };
  const want = new Map(expect.map((e) => { const [t, n] = e.split("="); return [t, BigInt(n)]; }));
  check(reader.statistics !== undefined, "summary has statistics");
  check(reader.chunkIndexes.length > 0, `summary has ${reader.chunkIndexes.length} chunk indexes`);
  check(reader.channelsById.size === want.size, `${reader.channelsById.size} channels, ${want.size} expected`);
  const counts = new Map();
  const first = new Map();
  for await (const msg of reader.readMessages()) {
    counts.set(msg.channelId, (counts.get(msg.channelId) ?? 0n) + 1n);
    if (!first.has(msg.channelId)) first.set(msg.channelId, msg);
  }
  let total = 0n;
  for (const [id, ch] of reader.channelsById) {
    const topic = ch.topic.replace(/^\//, "");
    const got = counts.get(id) ?? 0n;
    total += got;
    check(got === want.get(topic), `${ch.topic}: ${got} messages, ${want.get(topic)} rows in the recording`);
    check(reader.statistics.channelMessageCounts.get(id) === got, `${ch.topic}: statistics count ${reader.statistics.channelMessageCounts.get(id)}`);
    const schema = reader.schemasById.get(ch.schemaId);
    const props = Object.keys(JSON.parse(new TextDecoder().decode(schema.data)).properties);
    const m = first.get(id);
    const obj = JSON.parse(new TextDecoder().decode(m.data));
    check(ch.messageEncoding === "json" && schema.encoding === "jsonschema" &&
          props.every((p) => p in obj) && Object.keys(obj).length === props.length,
          `${ch.topic}: first message decodes as JSON with the schema's ${props.length} members`);
    check(m.logTime >= m.publishTime || m.publishTime - m.logTime < 1000000000n, `${ch.topic}: log time (receive) ${m.logTime}, publish time (source) ${m.publishTime}`);
  }
  check(reader.statistics.messageCount === total, `statistics: ${reader.statistics.messageCount} messages in all`);
  process.exit(fail ? 1 : 0);
}
main().catch((e) => { console.log("FAIL: " + e); process.exit(1); });
