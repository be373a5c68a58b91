"""`run --live`: a client speaking the Foxglove WebSocket protocol (a small
one here: the handshake, frames, subscribe, protobuf decoding) sees the
run's channels advertised and receives their messages while it runs."""

import base64
import json
import os
import socket
import struct
import subprocess
import time

import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

import stereoservo as ss
from conftest import run_cli


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Client:
    """A WebSocket client (RFC 6455) offering the Foxglove subprotocols."""

    def __init__(self, port: int, timeout: float = 10.0):
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: localhost:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                "Sec-WebSocket-Protocol: foxglove.websocket.v1, foxglove.sdk.v1\r\n\r\n"
            ).encode()
        )
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            self.buf += self.sock.recv(4096)
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        assert head.startswith(b"HTTP/1.1 101"), head
        self.subprotocol = [
            line.split(b":", 1)[1].strip().decode()
            for line in head.split(b"\r\n")
            if line.lower().startswith(b"sec-websocket-protocol")
        ][0]

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(1 << 16)
            if not chunk:
                raise EOFError("the server closed the connection")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def send_text(self, text: str):
        payload = text.encode()
        mask = os.urandom(4)
        header = bytes([0x81])
        n = len(payload)
        header += bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n)
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))

    def message(self):
        """The next whole message: ("text", str) or ("binary", bytes)."""
        parts, kind = [], None
        while True:
            b0, b1 = self._read(2)
            opcode, fin, n = b0 & 0x0F, b0 & 0x80, b1 & 0x7F
            if n == 126:
                (n,) = struct.unpack(">H", self._read(2))
            elif n == 127:
                (n,) = struct.unpack(">Q", self._read(8))
            payload = self._read(n)
            if opcode == 9:  # ping
                continue
            if opcode == 8:
                raise EOFError("closed")
            if opcode in (1, 2):
                kind = "text" if opcode == 1 else "binary"
            parts.append(payload)
            if fin:
                data = b"".join(parts)
                return (kind, data.decode()) if kind == "text" else (kind, data)


def decoder(channel):
    """A protobuf message class from a channel's advertised schema."""
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf", channel
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def watch(port: int, seconds: float):
    """Connects, collects the advertised channels, subscribes to all of
    them for `seconds`; returns (subprotocol, channels by topic, decoded
    /F1/state messages, messages received)."""
    client = Client(port)
    channels = {}
    while "/F1/state" not in channels or "/F1/left/image" not in channels:
        kind, data = client.message()
        if kind == "text":
            msg = json.loads(data)
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
    by_id = {c["id"]: c for c in channels.values()}
    client.send_text(
        json.dumps({"op": "subscribe", "subscriptions": [{"id": k, "channelId": k} for k in by_id]})
    )
    state_class = decoder(channels["/F1/state"])
    states, count, end = [], 0, time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            kind, data = client.message()
        except EOFError:
            break
        if kind != "binary" or data[0] != 1:
            continue
        subscription, _stamp = struct.unpack("<IQ", data[1:13])
        count += 1
        if by_id[subscription]["topic"] == "/F1/state":
            states.append(state_class.FromString(data[13:]))
    return client.subprotocol, channels, states, count


def test_a_live_client_is_advertised_the_channels_and_receives_decodable_messages(cli, tmp_path):
    port = free_port()
    out = tmp_path / "run"
    args = ["run", "--measure", "analytic", "--duration", "4", "--realtime", "--live", "--live-port", str(port)]
    proc = subprocess.Popen([str(cli), *args, "--quiet", "--out", str(out)], stderr=subprocess.PIPE, text=True)
    try:
        subprotocol, channels, states, count = watch(port, seconds=2.0)
    finally:
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert subprotocol == "foxglove.sdk.v1"
    assert {"/F1/left/image", "/F1/state", "/F1/features", "/tf", "/scene", "/events"} <= set(channels)
    assert len(states) >= 50, f"{len(states)} /F1/state messages in 2 s at 100 Hz"
    times = [s.t for s in states]
    assert times == sorted(times) and all(len(s.q) == 2 for s in states)
    # --realtime: about 100 camera frames a second, not the run's full speed.
    assert len(states) <= 300, len(states)
    print(f"live: {count} messages in 2 s ({count / 2:.0f}/s) over {len(channels)} channels")
    assert (out / "run.mcap").exists(), "the MCAP file is still written"


def test_a_port_in_use_is_refused_naming_it(cli, tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = run_cli(cli, "run", "--measure", "analytic", "--live", "--live-port", str(port), "--quiet",
                       "--out", str(tmp_path / "run"), check=False)
        assert done.returncode == 2, done.stderr
        assert f"--live-port {port}" in done.stderr
        assert not (tmp_path / "run").exists(), "nothing is written"
        with pytest.raises(ValueError, match=f"--live-port {port}"):
            ss.run("paper", measure="analytic", duration=0.5, live=port)
