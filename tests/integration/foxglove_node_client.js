// A viewer of `antnav foxglove` built on the reference client of the Foxglove WebSocket protocol
// (@foxglove/ws-protocol), with protobufjs decoding the schemas the server advertises.
//
//   node foxglove_node_client.js URL GOAL_X GOAL_Y TIMEOUT_S
//
// It checks nothing itself: it connects, records the advertised channels, subscribes to the scan,
// the path, the events and the ground truth, decodes every message, publishes one goal (and one
// publication the bridge must refuse), and prints one JSON line of what it saw when the run ends
// (a run_finished event) or at the timeout. The Python test judges the line.
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");

const [url, goalX, goalY, timeoutS] = process.argv.slice(2);
const WANTED = ["/scan", "/path", "/antnav/event", "/antnav/sim/state"];
const out = {
  subprotocol: null, channels: {}, decoded: {}, scans: [], paths: 0, path_points_max: 0, events: [],
  last_state: null, finished: null, statuses: [], errors: [], goal_sent: false,
};
const channels = new Map(); // id -> channel
const decoders = new Map(); // channel id -> (bytes) -> object
const subscriptions = new Map(); // subscription id -> channel
let subscribed = false;

function decoderFor(ch) {
  if (ch.encoding === "protobuf") {
    const set = descriptor.FileDescriptorSet.decode(Buffer.from(ch.schema, "base64"));
    const type = protobuf.Root.fromDescriptor(set).lookupType(ch.schemaName);
    return (bytes) => type.toObject(type.decode(bytes), { longs: Number, arrays: true, defaults: true });
  }
  if (ch.encoding === "json") {
    JSON.parse(ch.schema); // the JSON Schema itself must parse
    const text = new TextDecoder();
    return (bytes) => JSON.parse(text.decode(bytes));
  }
  throw new Error(`no decoder for ${ch.encoding}`);
}

function finish(code) {
  console.log(JSON.stringify(out));
  try { client.close(); } catch (e) { /* already closed */ }
  process.exit(code);
}

const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL, "foxglove.sdk.v1"]);
const client = new FoxgloveClient({ ws });
setTimeout(() => { out.errors.push("timeout"); finish(1); }, Number(timeoutS) * 1000);

client.on("open", () => { out.subprotocol = ws.protocol; });
client.on("error", (e) => { out.errors.push(String(e && e.message ? e.message : e)); });
client.on("close", () => { if (!out.finished) { out.errors.push("closed"); finish(1); } });
client.on("status", (s) => { out.statuses.push(s.message); });
client.on("advertise", (list) => {
  for (const ch of list) {
    channels.set(ch.id, ch);
    out.channels[ch.topic] = { schemaName: ch.schemaName, encoding: ch.encoding, schemaEncoding: ch.schemaEncoding };
  }
  const byTopic = new Map([...channels.values()].map((c) => [c.topic, c]));
  if (subscribed || !WANTED.every((t) => byTopic.has(t))) return;
  subscribed = true;
  for (const topic of WANTED) {
    const ch = byTopic.get(topic);
    decoders.set(ch.id, decoderFor(ch));
    subscriptions.set(client.subscribe(ch.id), ch);
  }
  // one publication the bridge must refuse, then the goal
  const bad = client.advertise({ topic: "/cmd_vel", encoding: "json", schemaName: "antnav.CmdVel" });
  client.sendMessage(bad, new TextEncoder().encode(JSON.stringify({ v: 1.0, omega: 0.0 })));
  const goal = client.advertise({ topic: "/set_goal", encoding: "json", schemaName: "foxglove.PoseInFrame" });
  const pose = { frame_id: "odom", pose: { position: { x: Number(goalX), y: Number(goalY), z: 0 },
                                           orientation: { x: 0, y: 0, z: 0, w: 1 } } };
  client.sendMessage(goal, new TextEncoder().encode(JSON.stringify(pose)));
  out.goal_sent = true;
});
client.on("message", ({ subscriptionId, data }) => {
  const ch = subscriptions.get(subscriptionId);
  if (!ch) return;
  let msg;
  try {
    msg = decoders.get(ch.id)(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
  } catch (e) {
    out.errors.push(`decode ${ch.topic}: ${e.message}`);
    return;
  }
  out.decoded[ch.topic] = (out.decoded[ch.topic] || 0) + 1;
  if (ch.topic === "/scan") {
    const r = msg.ranges || [];
    const stamp = msg.timestamp ? msg.timestamp.seconds * 1e9 + msg.timestamp.nanos : 0;
    if (out.scans.length < 5) {
      out.scans.push({ stamp, frame: msg.frameId, n: r.length, start: msg.startAngle, end: msg.endAngle,
                       finite: r.filter((x) => Number.isFinite(x)).length,
                       inf: r.filter((x) => x === Infinity).length, first: r.slice(0, 8).map(String) });
    }
  } else if (ch.topic === "/path") {
    out.paths += 1;
    const entity = (msg.entities || []).find((e) => e.id === "path");
    const pts = entity && entity.lines && entity.lines.length ? entity.lines[0].points.length : 0;
    out.path_points_max = Math.max(out.path_points_max, pts);
  } else if (ch.topic === "/antnav/sim/state") {
    out.last_state = { x: msg.x, y: msg.y, distance_to_goal: msg.distance_to_goal, stamp: msg.stamp };
  } else if (ch.topic === "/antnav/event") {
    out.events.push(msg.kind);
    if (msg.kind === "run_finished") {
      out.finished = msg.data;
      finish(0);
    }
  }
});
