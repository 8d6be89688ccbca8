"""Interop with the TypeScript libraries inside Foxglove and Lichtblick.

- @foxglove/ws-protocol, their WebSocket client, receives every message of a
  replay intact;
- @mcap/core, their MCAP reader, reads a `gearcm generate` shard with CRC
  validation: the same messages and metadata as the Python side; every JSON
  payload parses with JavaScript's JSON.parse, and every protobuf payload
  decodes with protobufjs from the file's FileDescriptorSet (what Foxglove
  does) into the values the Python side wrote.

Needs Node.js and a folder with the npm packages; skipped otherwise::

    npm install --prefix /some/dir @foxglove/ws-protocol ws @mcap/core fzstd protobufjs
    GEARCM_WS_PROTOCOL_NODE=/some/dir pytest tests/test_replay_interop.py
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("websockets")

from test_replay_helpers import read_messages, write_test_mcap  # noqa: E402

from synth.app.replay.server import ReplayServer  # noqa: E402

NODE_DIR = os.environ.get("GEARCM_WS_PROTOCOL_NODE")
pytestmark = pytest.mark.skipif(
    shutil.which("node") is None or not NODE_DIR
    or not (Path(NODE_DIR) / "node_modules" / "@foxglove" / "ws-protocol").is_dir(),
    reason="set GEARCM_WS_PROTOCOL_NODE to a folder with @foxglove/ws-protocol, ws, "
           "@mcap/core, fzstd and protobufjs installed")

CLIENT = r"""
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const crypto = require("crypto");
const client = new FoxgloveClient({ ws: new WebSocket(process.argv[2], [process.argv[3]]) });
const subs = new Map();
const out = [];
let times = 0, info = null;
client.on("serverInfo", (i) => { info = i; });
client.on("advertise", (chs) => {
  for (const c of chs) subs.set(client.subscribe(c.id), c.topic);
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const b = Buffer.from(data.buffer, data.byteOffset, data.byteLength);
  out.push([subs.get(subscriptionId), timestamp.toString(),
            crypto.createHash("sha256").update(b).digest("hex")]);
});
client.on("time", () => { times++; });
client.on("close", () => { console.log(JSON.stringify({ out, times, info })); process.exit(0); });
client.on("error", (e) => { console.error(String(e)); process.exit(1); });
setTimeout(() => { console.error("timeout"); process.exit(2); }, 20000);
"""


@pytest.mark.parametrize("subprotocol", ["foxglove.websocket.v1", "foxglove.sdk.v1"])
def test_reference_client_receives_the_file(tmp_path, subprotocol):
    path = write_test_mcap(tmp_path / "f.mcap")
    script = tmp_path / "client.js"
    script.write_text(CLIENT)
    server = ReplayServer(path, port=0, rate=20, exit_at_end=True)
    port = server.start()
    try:
        proc = subprocess.run(["node", str(script), f"ws://127.0.0.1:{port}", subprotocol],
                              capture_output=True, text=True, timeout=30,
                              env=dict(os.environ, NODE_PATH=str(Path(NODE_DIR) /
                                                                 "node_modules")))
    finally:
        server.join(10) or server.stop()
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    want = [[t, str(s), hashlib.sha256(d).hexdigest()] for t, s, d in read_messages(path)]
    assert got["out"] == want
    assert got["times"] > 0 and got["info"]["capabilities"] == ["time"]


READER = r"""
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { decompress } = require("fzstd");
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");
const fs = require("fs");
const crypto = require("crypto");
const buf = fs.readFileSync(process.argv[2]);
const handlers = { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) };
const readable = {
  size: async () => BigInt(buf.length),
  read: async (offset, length) => buf.subarray(Number(offset), Number(offset + length)),
};
const types = new Map();
function protoType(schema) {
  // As Foxglove: the schema data is a FileDescriptorSet, the schema name the message type.
  if (!types.has(schema.id)) {
    const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(schema.data));
    types.set(schema.id, root.lookupType(schema.name));
  }
  return types.get(schema.id);
}
function digest(obj) {
  // scalars as they are; float arrays as the SHA-256 of their float32 bytes
  const out = {};
  for (const [k, v] of Object.entries(obj)) {
    out[k] = Array.isArray(v) ? crypto.createHash("sha256").update(
      Buffer.from(new Float32Array(v).buffer)).digest("hex") : v;
  }
  return out;
}
(async () => {
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: handlers });
  const out = [], decoded = [];
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    const b = Buffer.from(m.data);
    const channel = reader.channelsById.get(m.channelId);
    if (channel.messageEncoding === "json") {
      JSON.parse(b.toString("utf8"));
    } else if (channel.messageEncoding === "protobuf") {
      const type = protoType(reader.schemasById.get(channel.schemaId));
      const obj = type.toObject(type.decode(m.data), { longs: Number, defaults: true,
                                                       arrays: true });
      decoded.push([channel.topic, digest(obj)]);
    } else {
      throw new Error("unexpected encoding " + channel.messageEncoding);
    }
    out.push([channel.topic, m.logTime.toString(),
              crypto.createHash("sha256").update(b).digest("hex")]);
  }
  const meta = [];
  for await (const m of reader.readMetadata()) meta.push(m.name);
  // A linear read validates the chunk and data-section CRCs as well.
  const stream = new McapStreamReader({ decompressHandlers: handlers, validateCrcs: true });
  stream.append(buf);
  let records = 0, rec;
  while ((rec = stream.nextRecord())) records++;
  console.log(JSON.stringify({ out, decoded, meta, records, done: stream.done(),
                               messageCount: reader.statistics.messageCount.toString() }));
})().catch((e) => { console.error(String(e)); process.exit(1); });
"""


def _python_digest(schema_name: str, data: bytes) -> dict:
    """What the reader script prints for a protobuf message, from the Python decoder."""
    import numpy as np

    from synth.dataset.mcap_io import PROTO_MESSAGES

    msg = next(m for m in PROTO_MESSAGES if f"gearcm.{m.name}" == schema_name)
    out = {}
    for f in msg.fields:
        v = msg.decode(data)[f.name]
        name = "".join(w if i == 0 else w.capitalize() for i, w in enumerate(f.name.split("_")))
        if f.repeated:
            out[name] = hashlib.sha256(np.asarray(v, np.float32).tobytes()).hexdigest()
        elif f.type == "float":
            out[name] = float(np.float32(v))
        else:
            out[name] = v
    return out


def test_typescript_mcap_reader_opens_a_generated_shard(tmp_path):
    import test_dataset_doubles as doubles

    from synth.dataset import generate, loads_spec

    spec = loads_spec("[dataset]\nseed = 4\nrecords_per_shard = 4\n[parameters]\n"
                      "crack_level_pct = [0, 50]\nrpm = [900, 1200]\nsnr_db = [\"none\"]\n"
                      "duration_s = [0.2]\nfs_hz = [25600]\n[output]\nmcap_block = 1024\n")
    generate(spec, tmp_path / "ds", simulate=doubles.fake_simulate, workers=1, progress=False)
    shard = tmp_path / "ds" / "mcap" / "part-00000.mcap"
    script = tmp_path / "reader.js"
    script.write_text(READER)
    proc = subprocess.run(["node", str(script), str(shard)], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ, NODE_PATH=str(Path(NODE_DIR) /
                                                                         "node_modules")))
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    want = [[t, str(s), hashlib.sha256(d).hexdigest()] for t, s, d in read_messages(shard)]
    assert got["out"] == want and int(got["messageCount"]) == len(want)
    assert sorted(got["meta"]) == ["gearcm.dataset", "gearcm.scenarios"]
    assert got["done"] and got["records"] > len(want)
    from mcap.reader import make_reader

    with open(shard, "rb") as f:
        ours = [[c.topic, _python_digest(s.name, m.data)] for s, c, m in
                make_reader(f).iter_messages() if c.message_encoding == "protobuf"]
    assert {t for t, _ in ours} == {"/accel_y", "/accel_y/stats", "/accel_y/spectrum", "/tach"}
    assert got["decoded"] == ours
