"""The live Foxglove server: bound to 127.0.0.1, it advertises the visualiser's topics with their
ros2msg schemas and sends a subscribed client the exact bytes logged (a minimal WebSocket
client of the Foxglove protocol, on loopback)."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time

import pytest
from scenes import SYSTEM, make_step

pytest.importorskip('foxglove')

from cbf_transport_common import topics as T  # noqa: E402
from cbf_transport_viz import markers as mk  # noqa: E402
from cbf_transport_viz.foxglove_live import FoxgloveLive  # noqa: E402
from cbf_transport_viz.marker_cdr import marker_array_bytes  # noqa: E402

TIMEOUT = 10.0


class WsClient:
    """Just enough of RFC 6455 for the test: the upgrade, masked text frames out, frames in."""

    def __init__(self, port: int, protocol: str = 'foxglove.sdk.v1'):
        self.sock = socket.create_connection(('127.0.0.1', port), timeout=TIMEOUT)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f'GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n'
                           f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                           f'Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {protocol}\r\n\r\n').encode())
        head = b''
        while b'\r\n\r\n' not in head:
            head += self.sock.recv(1)
        assert head.startswith(b'HTTP/1.1 101'), head

    def _exact(self, n: int) -> bytes:
        out = b''
        while len(out) < n:
            chunk = self.sock.recv(n - len(out))
            assert chunk, 'the server closed the connection'
            out += chunk
        return out

    def recv(self) -> tuple[int, bytes]:
        b0, b1 = self._exact(2)
        n = b1 & 0x7F
        if n == 126:
            (n,) = struct.unpack('>H', self._exact(2))
        elif n == 127:
            (n,) = struct.unpack('>Q', self._exact(8))
        return b0 & 0x0F, self._exact(n)

    def send_json(self, doc: dict) -> None:
        data = json.dumps(doc).encode()
        mask = os.urandom(4)
        head = bytes([0x81]) + (bytes([0x80 | len(data)]) if len(data) < 126
                                else bytes([0x80 | 126]) + struct.pack('>H', len(data)))
        self.sock.sendall(head + mask + bytes(b ^ mask[k % 4] for k, b in enumerate(data)))

    def next_json(self, op: str) -> dict:
        while True:
            code, data = self.recv()
            if code == 1:
                doc = json.loads(data)
                if doc.get('op') == op:
                    return doc

    def close(self) -> None:
        self.sock.close()


def test_a_local_client_receives_the_markers():
    fox = FoxgloveLive(0)
    client = None
    try:
        assert fox.port > 0 and not fox.watched()
        assert listening_addresses(fox.port) == {'127.0.0.1'}, 'bound to loopback only'
        client = WsClient(fox.port)
        adv = client.next_json('advertise')
        chans = {c['topic']: c for c in adv['channels']}
        assert set(chans) == set(T.viz_topics())
        m = chans[T.VIZ_MARKERS]
        assert (m['encoding'], m['schemaName'], m['schemaEncoding']) == \
            ('cdr', 'visualization_msgs/msg/MarkerArray', 'ros2msg')
        assert 'geometry_msgs/Point' in m['schema'], 'nested definitions are included'
        client.send_json({'op': 'subscribe', 'subscriptions': [{'id': 7, 'channelId': m['id']}]})
        blob = marker_array_bytes(mk.flight_markers(make_step(), SYSTEM))
        wait_until(fox.watched, 'the subscription to reach the server')
        fox.log(T.VIZ_MARKERS, blob)
        while True:
            code, data = client.recv()
            if code == 2:                  # binary: op 1 = message data
                break
        op, sub, log_time = struct.unpack_from('<BIQ', data)
        assert (op, sub) == (1, 7) and log_time > 0
        assert data[13:] == blob
    finally:
        if client is not None:
            client.close()
        fox.close()


def wait_until(predicate, what: str) -> None:
    deadline = time.monotonic() + TIMEOUT
    while not predicate():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.01)


def listening_addresses(port: int) -> set[str]:
    """The local IPv4/IPv6 addresses with a socket listening on ``port`` (/proc/net/tcp*)."""
    out = set()
    for name in ('/proc/net/tcp', '/proc/net/tcp6'):
        try:
            lines = open(name).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(':')
            if state == '0A' and int(p, 16) == port:          # 0A: LISTEN
                raw = bytes.fromhex(addr)
                if len(raw) == 4:
                    out.add(socket.inet_ntop(socket.AF_INET, raw[::-1]))
                else:
                    words = b''.join(raw[k:k + 4][::-1] for k in range(0, 16, 4))
                    out.add(socket.inet_ntop(socket.AF_INET6, words))
    return out
