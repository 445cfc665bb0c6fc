// Foxglove's own client against quad's live bridge: FoxgloveClient (@foxglove/ws-protocol) over the `ws`
// WebSocket, messages decoded from the advertised ros2msg schema with @foxglove/rosmsg and
// @foxglove/rosmsg2-serialization (what the Foxglove app decodes ROS 2 channels with).
//
//   node client.mjs URL SECONDS TOPIC [TOPIC ...]
//
// Prints one JSON line per message: {"topic", "logTime" (ns, as a string), "message" (decoded)}, then
// {"done": true, "subprotocol", "statuses", "channels"}. Exits 2 on a connection error.
//
// foxglove-sdk 0.30.3's server accepts only the subprotocol "foxglove.sdk.v1", and FoxgloveClient names
// "foxglove.websocket.v1" (FoxgloveClient.SUPPORTED_SUBPROTOCOL); the client takes any WebSocket, so this one
// is opened offering both, as the Foxglove app does.
import rosmsg from "@foxglove/rosmsg";
import serialization from "@foxglove/rosmsg2-serialization";
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

// CommonJS packages: their exports come as the default import.
const { parse } = rosmsg;
const { MessageReader } = serialization;
const { FoxgloveClient } = wsProtocol;

const [url, seconds, ...topics] = process.argv.slice(2);
if (!url || !seconds || topics.length === 0) {
  console.error("usage: node client.mjs URL SECONDS TOPIC [TOPIC ...]");
  process.exit(64);
}

const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL, "foxglove.sdk.v1"]);
const client = new FoxgloveClient({ ws });
const readers = new Map(); // subscription id -> {topic, reader}
const statuses = [];
const channels = {};

// JSON cannot hold BigInt or typed arrays: write them as a decimal string and a plain array.
function plain(_key, value) {
  if (typeof value === "bigint") return value.toString();
  if (ArrayBuffer.isView(value)) return Array.from(value);
  return value;
}

client.on("advertise", (advertised) => {
  for (const channel of advertised) {
    channels[channel.topic] = { encoding: channel.encoding, schemaName: channel.schemaName,
                                schemaEncoding: channel.schemaEncoding };
    if (!topics.includes(channel.topic)) continue;
    if (channel.encoding !== "cdr" || channel.schemaEncoding !== "ros2msg") {
      console.error(`${channel.topic}: cannot decode ${channel.encoding} / ${channel.schemaEncoding}`);
      continue;
    }
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    readers.set(client.subscribe(channel.id), { topic: channel.topic, reader });
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const entry = readers.get(subscriptionId);
  if (!entry) return;
  const message = entry.reader.readMessage(data);
  process.stdout.write(JSON.stringify({ topic: entry.topic, logTime: timestamp, message }, plain) + "\n");
});
client.on("status", (status) => statuses.push(status));
client.on("error", (error) => {
  console.error(`error: ${error?.message ?? error}`);
});

let opened = false;
client.on("open", () => {
  opened = true;
});
client.on("close", () => {
  finish(opened ? 0 : 2);
});

let finished = false;
let timer = null;
function finish(code) {
  if (finished) return;
  finished = true;
  clearTimeout(timer); // nothing left to wait for: node exits once stdout is written
  process.stdout.write(JSON.stringify({ done: true, subprotocol: ws.protocol, statuses, channels }) + "\n");
  ws.terminate();
  process.exitCode = code;
}

timer = setTimeout(() => finish(opened ? 0 : 2), Number(seconds) * 1000);
