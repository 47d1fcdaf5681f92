"""Test helpers for the MAVLink tests: free loopback ports and a scripted PX4 stand-in."""
from __future__ import annotations

from coni_tracker.px4 import mav

mavlink = mav.mavlink
OFFBOARD = mav.px4_custom_mode(mav.MAIN_OFFBOARD)
LOITER = mav.px4_custom_mode(mav.MAIN_AUTO, mav.AUTO_LOITER)
free_port = mav.free_udp_port


class Autopilot:
    """A scripted PX4 stand-in: heartbeats on demand, records what it receives."""

    def __init__(self, port: int, system: int = 1, key: bytes | None = None):
        self.conn = mav.mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}',
                                                   source_system=system, source_component=1)
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.custom_mode, self.armed = LOITER, False
        self.received: list = []

    def heartbeat(self):
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                                     base, self.custom_mode, mavlink.MAV_STATE_STANDBY)

    def ack(self, command: int, result: int):
        self.conn.mav.command_ack_send(command, result)

    def read(self, kind: str | None = None) -> list:
        out = []
        while (m := self.conn.recv_msg()) is not None:
            if m.get_type() != 'BAD_DATA':
                self.received.append(m)
                out.append(m)
        return [m for m in out if kind is None or m.get_type() == kind]

    def close(self):
        self.conn.close()


def frame(msg, system: int = 1, component: int = 1) -> bytes:
    """One MAVLink 2 frame of `msg` (unsigned), as a sender with these ids packs it."""
    return bytes(msg.pack(mavlink.MAVLink(None, srcSystem=system, srcComponent=component)))


def heartbeat_frame(system: int = 1, kind: int = mavlink.MAV_TYPE_QUADROTOR,
                    autopilot: int = mavlink.MAV_AUTOPILOT_PX4) -> bytes:
    """A HEARTBEAT frame; by default an autopilot's."""
    return frame(mavlink.MAVLink_heartbeat_message(
        kind, autopilot, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LOITER,
        mavlink.MAV_STATE_STANDBY, 3), system)


LONG_HEADER = bytes([0xFD, 255, 0, 0, 0, 1, 1, 33, 0, 0])
"""A MAVLink 2 header announcing a 255-byte payload, with nothing after it: a stream parser
waits for the next 257 bytes (whatever datagrams they come in) to complete it."""


class Sender:
    """A plain UDP socket on a free loopback port that writes datagrams to `port` and counts
    what it receives back."""

    def __init__(self, port: int):
        import socket
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.setblocking(False)
        self.dest = ('127.0.0.1', port)

    def send(self, data: bytes):
        self.sock.sendto(data, self.dest)

    def received(self) -> int:
        """Datagrams received since the last call."""
        n = 0
        while True:
            try:
                self.sock.recv(65536)
            except BlockingIOError:
                return n
            n += 1

    def close(self):
        self.sock.close()
