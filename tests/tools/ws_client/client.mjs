// A client of the Foxglove WebSocket protocol, for tests/integration/test_viz.py.
//
// It connects with Foxglove's own client library (@foxglove/ws-protocol, over the `ws`
// WebSocket), offering the subprotocols foxglove.sdk.v1 (what Foxglove SDK servers speak: the
// same protocol as foxglove.websocket.v1, renamed) and foxglove.websocket.v1, and reports the
// one the server chose. It subscribes to every channel the server
// advertises, decodes each message by its channel's schema (protobuf: from the advertised
// FileDescriptorSet, with protobufjs; json: JSON.parse) and prints one JSON report on stdout:
// the server info, and per channel its advertisement, when its first message came (seconds
// after the subscription), how many came, and the first decoded message.
//
//   node client.mjs ws://127.0.0.1:8765 [SECONDS [HOLD]]
//
// It stops when every channel has had a message (and the server its time, if it has the time
// capability), or SECONDS (default 5) after subscribing;
// with HOLD, not before HOLD seconds after subscribing (to watch a session for a while).
// Exit code 0 when the report was printed, 1 on a connection or decoding error (on stderr).

import wsProtocol from '@foxglove/ws-protocol';
import protobuf from 'protobufjs';
import descriptor from 'protobufjs/ext/descriptor/index.js';
import WebSocket from 'ws';

const { FoxgloveClient } = wsProtocol;

const url = process.argv[2];
const seconds = Number(process.argv[3] ?? 5);
const hold = Number(process.argv[4] ?? 0);
if (!url || !(seconds > 0) || !(hold >= 0)) {
  process.stderr.write('usage: node client.mjs ws://HOST:PORT [SECONDS [HOLD]]\n');
  process.exit(2);
}

const channels = new Map(); // channel id -> {channel, decode, subscribedAt, firstAfter, count, first}
const bySubscription = new Map();
let serverInfo = null;
let times = 0;
let deadline = null;
let held = hold === 0;
let reported = false;

function fail(message) {
  process.stderr.write(`ws_client: ${message}\n`);
  process.exit(1);
}

function decoder(channel) {
  if (channel.encoding === 'json') {
    const text = new TextDecoder();
    return (view) => JSON.parse(text.decode(view));
  }
  if (channel.encoding === 'protobuf') {
    const bytes = Buffer.from(channel.schema, 'base64');
    const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(bytes));
    const type = root.lookupType(channel.schemaName);
    return (view) => type.toObject(
      type.decode(new Uint8Array(view.buffer, view.byteOffset, view.byteLength)),
      { longs: Number, enums: String, defaults: true, arrays: true });
  }
  throw new Error(`channel ${channel.topic}: no decoder for encoding ${channel.encoding}`);
}

function report() {
  if (reported) return;
  const out = {
    subprotocol: ws.protocol,
    serverInfo,
    timeMessages: times,
    channels: [...channels.values()].map((c) => ({
      topic: c.channel.topic,
      encoding: c.channel.encoding,
      schemaName: c.channel.schemaName,
      schemaEncoding: c.channel.schemaEncoding ?? null,
      schema: c.channel.encoding === 'json' ? c.channel.schema : null,
      firstAfter: c.firstAfter,
      count: c.count,
      first: c.first,
    })),
  };
  process.stdout.write(JSON.stringify(out) + '\n');
  // Close the connection cleanly (the server logs a reset otherwise), then exit.
  reported = true;
  ws.close(1000);
  setTimeout(() => process.exit(0), 2000).unref();
}

function done() {
  // A server with the time capability must also have sent its clock (it may come after the
  // messages of the same batch).
  const clock = times > 0 || !(serverInfo?.capabilities ?? []).includes('time');
  return clock && channels.size > 0 && [...channels.values()].every((c) => c.count > 0);
}

const ws = new WebSocket(url, ['foxglove.sdk.v1', FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
client.on('error', (error) => fail(`connection error: ${error?.message ?? error}`));
client.on('close', () => {
  if (reported) process.exit(0);
  if (deadline !== null) report();
  else fail('closed before any advertisement');
});
client.on('serverInfo', (info) => { serverInfo = info; });
client.on('time', () => { times += 1; if (held && done()) report(); });
client.on('advertise', (advertised) => {
  for (const channel of advertised) {
    let decode;
    try {
      decode = decoder(channel);
    } catch (error) {
      fail(`channel ${channel.topic}: bad schema: ${error.message}`);
    }
    const entry = { channel, decode, subscribedAt: performance.now(), firstAfter: null, count: 0, first: null };
    channels.set(channel.id, entry);
    bySubscription.set(client.subscribe(channel.id), entry);
  }
  if (deadline === null) {
    deadline = setTimeout(report, Math.max(seconds, hold) * 1000);
    setTimeout(() => { held = true; if (done()) report(); }, hold * 1000);
  }
});
client.on('message', ({ subscriptionId, data }) => {
  const entry = bySubscription.get(subscriptionId);
  if (!entry || reported) return;
  let message;
  try {
    message = entry.decode(data);
  } catch (error) {
    fail(`channel ${entry.channel.topic}: message does not decode: ${error.message}`);
  }
  if (entry.count === 0) {
    entry.firstAfter = (performance.now() - entry.subscribedAt) / 1000;
    entry.first = message;
  }
  entry.count += 1;
  if (held && done()) report();
});
