"""Test-side readers of what antnav gives Foxglove, written without antnav's code (antnav's decoder
reads only the source recordings, the reference the Foxglove messages are compared with).

- `Decoders`: messages decoded from the schema a file or a server hands over: protobuf classes
  built with google.protobuf from the stored FileDescriptorSet, JSON parsed with json.
- `FoxgloveWsClient`: a minimal client of the Foxglove WebSocket protocol over `websockets`
  (JSON control messages, binary message data), as the protocol's spec describes it.
- `grid_codes`, `scan_ranges`, `path_points`: the fields the acceptance checks compare.
"""
from __future__ import annotations

import asyncio
import base64
import json
import struct

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

# foxglove-sdk serves the protocol under the name foxglove.sdk.v1 and refuses a client that offers
# only the older foxglove.websocket.v1 (docs/foxglove.md); a client offers both, as the app does.
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]


class Decoders:
    """One decoder per (schema name, encoding, schema bytes), built on first use."""

    def __init__(self):
        self._cache: dict[tuple, object] = {}

    def decode(self, schema_name: str, schema_encoding: str, schema_data: bytes, data: bytes):
        key = (schema_name, schema_encoding, bytes(schema_data))
        decoder = self._cache.get(key)
        if decoder is None:
            if schema_encoding == "protobuf":
                fds = descriptor_pb2.FileDescriptorSet.FromString(bytes(schema_data))
                pool = descriptor_pool.DescriptorPool()
                for f in fds.file:
                    pool.Add(f)
                cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))
                decoder = cls.FromString
            elif schema_encoding == "jsonschema":
                json.loads(bytes(schema_data))  # the schema itself must be JSON
                decoder = lambda raw: json.loads(bytes(raw))  # noqa: E731
            else:
                raise ValueError(f"no decoder for schema encoding {schema_encoding!r}")
            self._cache[key] = decoder
        return decoder(data)


def scan_ranges(laser_scan) -> np.ndarray:
    return np.asarray(list(laser_scan.ranges), np.float64)


def grid_codes(grid) -> np.ndarray:
    """The int8 field named "code" of a foxglove.Grid, as a (rows, cols) array."""
    field = next(f for f in grid.fields if f.name == "code")
    cols = grid.column_count
    raw = np.frombuffer(grid.data, np.uint8)
    rows = len(raw) // grid.row_stride
    cells = raw.reshape(rows, grid.row_stride)[:, : cols * grid.cell_stride].reshape(rows, cols, grid.cell_stride)
    return cells[:, :, field.offset].view(np.int8)


def path_points(scene_update) -> np.ndarray:
    """(x, y) of the line strip of the "path" entity of a foxglove.SceneUpdate."""
    entity = next(e for e in scene_update.entities if e.id == "path")
    if not entity.lines:
        return np.zeros((0, 2))
    return np.array([(p.x, p.y) for p in entity.lines[0].points], np.float64).reshape(-1, 2)


class FoxgloveWsClient:
    """connect(), then channels (topic -> advertised channel), subscribe(topics), next_message(),
    advertise(), publish(). Only what the tests need of the protocol."""

    def __init__(self, url: str):
        self.url = url
        self.ws = None
        self.server_info: dict = {}
        self.channels: dict[str, dict] = {}
        self.statuses: list[dict] = []
        self._subs: dict[int, dict] = {}
        self._next_sub = 1
        self._next_client_channel = 1

    async def connect(self, open_timeout: float = 10.0, **kw) -> "FoxgloveWsClient":
        import websockets

        self.ws = await websockets.connect(self.url, subprotocols=SUBPROTOCOLS, open_timeout=open_timeout,
                                           max_size=None, **kw)
        return self

    async def close(self) -> None:
        if self.ws is not None:
            await self.ws.close()

    async def wait_channels(self, topics, timeout: float) -> None:
        """Read control messages until every topic in `topics` is advertised."""
        async def until():
            while not set(topics) <= set(self.channels):
                await self._read_one()
        await asyncio.wait_for(until(), timeout)

    async def subscribe(self, topics) -> None:
        subs = []
        for topic in topics:
            ch = self.channels[topic]
            sid = self._next_sub
            self._next_sub += 1
            self._subs[sid] = ch
            subs.append({"id": sid, "channelId": ch["id"]})
        await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    async def next_message(self, timeout: float):
        """(channel, log time ns, payload) of the next message data frame."""
        async def until():
            while True:
                item = await self._read_one()
                if item is not None:
                    return item
        return await asyncio.wait_for(until(), timeout)

    async def advertise(self, topic: str, schema_name: str, encoding: str = "json") -> int:
        cid = self._next_client_channel
        self._next_client_channel += 1
        await self.ws.send(json.dumps({"op": "advertise", "channels": [
            {"id": cid, "topic": topic, "encoding": encoding, "schemaName": schema_name}]}))
        return cid

    async def publish(self, channel_id: int, payload: bytes) -> None:
        await self.ws.send(struct.pack("<BI", 1, channel_id) + payload)

    async def _read_one(self):
        frame = await self.ws.recv()
        if isinstance(frame, (bytes, bytearray)):
            if frame[0] == 1:  # message data: subscription id, log time, payload
                sid, log_time = struct.unpack_from("<IQ", frame, 1)
                return self._subs.get(sid), log_time, bytes(frame[13:])
            return None  # time and other binary frames
        msg = json.loads(frame)
        op = msg.get("op")
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            for ch in msg["channels"]:
                self.channels[ch["topic"]] = ch
        elif op == "unadvertise":
            gone = set(msg["channelIds"])
            self.channels = {t: c for t, c in self.channels.items() if c["id"] not in gone}
        elif op == "status":
            self.statuses.append(msg)
        return None


def channel_schema(channel: dict) -> tuple[str, str, bytes]:
    """(name, encoding, bytes) of an advertised channel's schema (protobuf schemas travel as base64)."""
    enc = channel.get("schemaEncoding", "")
    raw = channel["schema"]
    data = base64.b64decode(raw) if enc == "protobuf" else raw.encode()
    return channel["schemaName"], enc, data


# ------------------------------------------------------------------------------ exported files
def read_mcap(path: str):
    """[(schema, channel, message)] of a finished MCAP file, with the `mcap` package's own reader."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        reader = make_reader(fh)
        return list(reader.iter_messages(log_time_order=False))


def decode_exported(path: str, decoders: Decoders | None = None) -> dict:
    """(Foxglove topic, log time, publish time) -> [decoded message] of every message of an exported
    file that is not a raw antnav channel, each decoded with the schema stored in the file."""
    decoders = decoders or Decoders()
    out: dict[tuple, list] = {}
    for schema, channel, message in read_mcap(path):
        if channel.message_encoding == "msgpack":
            continue
        assert schema is not None, channel.topic
        assert (channel.message_encoding, schema.encoding) in (("protobuf", "protobuf"), ("json", "jsonschema"))
        decoded = decoders.decode(schema.name, schema.encoding, schema.data, message.data)
        out.setdefault((channel.topic, message.log_time, message.publish_time), []).append(decoded)
    return out


def _same_float(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def _json_value(value):
    if isinstance(value, np.ndarray):
        value = value.astype(np.float64).tolist() if value.dtype.kind == "f" else value.tolist()
        return _json_value(value)
    if isinstance(value, list):
        return [_json_value(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_value(v) for k, v in value.items()}
    return value


def compare_export(source: str, exported: str, robot: str = "sim") -> dict:
    """Check that each antnav message of `source` is in `exported` as its Foxglove messages, field by
    field: scan ranges, grid cells, path points, poses, and every field of the JSON form. Returns
    counts per kind; raises AssertionError at the first difference."""
    from antnav.messages import MessageError, decode_any

    found = decode_exported(exported)
    prefix = f"antnav/{robot}/"
    counts: dict[str, int] = {}

    def one(topic, message):
        hits = found.get((topic, message.log_time, message.publish_time))
        assert hits and len(hits) == 1, f"{topic} at {message.log_time}: {hits and len(hits)} exported messages"
        counts[topic] = counts.get(topic, 0) + 1
        return hits[0]

    for _schema, channel, message in read_mcap(source):
        if not channel.topic.startswith(prefix):
            continue
        topic = channel.topic[len(prefix):]
        try:
            msg = decode_any(message.data)
        except MessageError:
            continue
        js = one(f"/antnav/{topic}", message)
        for name, value in js.items():
            assert value == _json_value(getattr(msg, name)), (topic, name)
        if msg.TYPE == "Scan":
            fg = one(f"/{topic}", message)
            assert _same_float(scan_ranges(fg), msg.ranges.astype(np.float64)), topic
            assert np.isclose(fg.start_angle, msg.angle_min)
            n = len(msg.ranges)
            assert np.isclose(fg.end_angle, msg.angle_min + (n - 1) * msg.angle_increment)
            assert fg.frame_id == msg.frame
            assert fg.timestamp.seconds * 10**9 + fg.timestamp.nanos == msg.stamp
        elif msg.TYPE == "Grid":
            fg = one(f"/{topic}", message)
            np.testing.assert_array_equal(grid_codes(fg), msg.cells)
            assert fg.frame_id == "odom"
            assert np.isclose(fg.pose.position.x, msg.origin_x - msg.resolution / 2)
            assert np.isclose(fg.pose.position.y, msg.origin_y - msg.resolution / 2)
            assert np.isclose(fg.cell_size.x, msg.resolution) and fg.column_count == msg.cells.shape[1]
        elif msg.TYPE == "Path":
            fg = one(f"/{topic}", message)
            np.testing.assert_array_equal(path_points(fg), msg.waypoints.astype(np.float64))
        elif msg.TYPE == "Odometry":
            tf = one("/tf", message).transforms
            assert (tf[0].parent_frame_id, tf[0].child_frame_id) == ("odom", "base_link")
            assert (tf[0].translation.x, tf[0].translation.y) == (msg.x, msg.y)
            assert np.isclose(2 * np.arctan2(tf[0].rotation.z, tf[0].rotation.w), msg.yaw)
            assert (tf[1].parent_frame_id, tf[1].child_frame_id) == ("base_link", "laser")
            pose = one("/pose", message).pose
            assert (pose.position.x, pose.position.y) == (msg.x, msg.y)
        elif msg.TYPE == "Event":
            log = one("/log", message)
            assert log.name == msg.source and log.message.startswith(msg.kind)
    return counts
