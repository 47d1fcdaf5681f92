"""`coni-tracker-demo --foxglove PORT`: a Foxglove WebSocket client connected while the demo
flies gets the server info, the channels and live messages. The Foxglove SDK serves the v1
message protocol of foxglove/ws-protocol (serverInfo, advertise, subscribe, binary message
data) under the subprotocol name foxglove.sdk.v1, which the Foxglove app speaks."""
import json
import re
import struct
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip('rclpy')
pytest.importorskip('foxglove')
ws_client = pytest.importorskip('websockets.sync.client')

import ros_support  # noqa: E402

ros_support.isolate()
SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01          # binary opcode of a message on a subscription


def _start_demo(tmp_path):
    demo = subprocess.Popen(
        [sys.executable, '-m', 'coni_tracker.tools.demo', '--scenario', 'high_dynamic',
         '--duration', '6', '--out', str(tmp_path), '--quiet', '--foxglove', '0'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    found = threading.Event()

    def drain():                                   # the demo must never block on its stderr
        for line in demo.stderr:
            lines.append(line)
            if 'live view on ws://' in line:
                found.set()
    threading.Thread(target=drain, daemon=True).start()
    assert found.wait(120.0), ''.join(lines)
    port = int(re.search(r'ws://127\.0\.0\.1:(\d+)', ''.join(lines)).group(1))
    return demo, port, lines


def test_a_foxglove_client_gets_the_channels_and_live_messages(tmp_path):
    demo, port, lines = _start_demo(tmp_path)
    try:
        with ws_client.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                               open_timeout=30) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            info = json.loads(ws.recv(timeout=30))
            assert info['op'] == 'serverInfo' and info['name'] == 'coni_tracker'
            channels = {}
            while len(channels) < 6:
                msg = json.loads(ws.recv(timeout=30))
                if msg['op'] == 'advertise':
                    channels.update({c['topic']: c for c in msg['channels']})
            assert {'/tf', '/uav/pose', '/uav/reference', '/uav/prediction', '/uav/tracking',
                    '/uav/setpoint'} <= set(channels)
            assert channels['/uav/pose']['schemaName'] == 'foxglove.PoseInFrame'
            wanted = {0: '/uav/tracking', 1: '/uav/pose', 2: '/uav/prediction', 3: '/tf'}
            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': sub, 'channelId': channels[topic]['id']}
                for sub, topic in wanted.items()]}))
            received = {sub: 0 for sub in wanted}
            errors = []
            deadline = time.monotonic() + 120.0
            while min(received.values()) < 10 and time.monotonic() < deadline:
                frame = ws.recv(timeout=60)
                if isinstance(frame, str):         # status, further advertisements
                    continue
                assert frame[0] == MESSAGE_DATA
                sub, _log_time = struct.unpack_from('<IQ', frame, 1)
                received[sub] += 1
                if wanted[sub] == '/uav/tracking':
                    errors.append(json.loads(frame[13:])['error'])
            assert min(received.values()) >= 10, received
            # live values of the flight, not placeholders: the tracking error is small
            assert 0.0 < min(errors) < 0.5
    finally:
        code = demo.wait(timeout=300)
    assert code == 0, ''.join(lines[-30:])
