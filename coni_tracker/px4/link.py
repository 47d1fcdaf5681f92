"""The bridge's link to the autopilot: a UDP transport for pymavlink that parses each datagram on
its own and talks to one address, the autopilot's.

    conn = connect('udpin:127.0.0.1:14540', 1, 191)   # UdpLink; tcp: and serial: pymavlink's
    msg = conn.recv_msg()                             # None when nothing is waiting
    conn.lock(conn.last_address)                      # the autopilot's HEARTBEAT came from there

pymavlink's UDP links feed every datagram, from whoever sent it, into one stream parser (a
truncated frame from any local socket swallows the frames after it) and send to every address
that ever wrote to them. Here each datagram is a whole unit: the parser starts afresh at its
first byte, and a frame the datagram ends inside is reported as BAD_DATA, so garbage never
reaches the next datagram. Once locked, the link sends only to the locked address, and
datagrams from any other address are dropped unparsed and counted (`foreign_datagrams`).
Before the lock a listening link (udpin:) sends nothing; udpout: is locked to its destination
from the start. The parser is pymavlink's (`mavlink.MAVLink`, signing included): `setup_signing`
and `mav.*_send` work as on any pymavlink connection.
"""
from __future__ import annotations

import re
import socket
from collections import deque

from coni_tracker.px4 import mav

mavlink = mav.mavlink

LISTEN_SCHEMES = ('udpin:', 'udp:')
SEND_SCHEME = 'udpout:'
REFUSED_SCHEMES = ('udpbcast:', 'mcast:')
BARE_ADDRESS = re.compile(r'[\w.-]+:\d+')
DATAGRAM_MAX_BYTES = 65535
RECEIVE_BUFFER_BYTES = 1 << 20
"""Requested socket receive buffer (the kernel caps it at net.core.rmem_max): room for a burst
of datagrams between two reads, so that a flood from other sockets does not crowd the
autopilot's datagrams out of the buffer."""
DROPS_PER_READ = 1024
"""Foreign datagrams one `recv_msg` call drops at most before it returns None (the caller's
loop is bounded by messages, and dropped datagrams yield none)."""


def parse_address(url: str, text: str) -> tuple[str, int]:
    """(host, port) of 'HOST:PORT'; ValueError naming `url` otherwise."""
    host, sep, port = text.rpartition(':')
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f'url {url!r}: UDP links need HOST:PORT')
    return host, int(port)


class UdpLink(mav.mavutil.mavfile):
    """A pymavlink connection over one UDP socket, one parse per datagram, one peer address
    (see the module docstring)."""

    def __init__(self, url: str, source_system: int, source_component: int):
        scheme = next((s for s in (*LISTEN_SCHEMES, SEND_SCHEME) if url.startswith(s)), None)
        if scheme is None:
            raise ValueError(f'url {url!r}: not a UDP link (udpin:, udp: or udpout:)')
        host, port = parse_address(url, url[len(scheme):])
        self.listening = scheme in LISTEN_SCHEMES
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
            if self.listening:
                self.sock.bind((host, port))
                self.peer: tuple[str, int] | None = None
            else:
                self.peer = (socket.gethostbyname(host), port)
            self.sock.setblocking(False)
        except OSError as exc:
            self.sock.close()
            raise ValueError(f'url {url!r}: {exc.strerror or exc}') from None
        self.foreign_datagrams = 0
        """Datagrams dropped because they came from another address than the locked one."""
        self.send_errors = 0
        """Datagrams the socket refused to send (e.g. ENOBUFS, or nobody listening)."""
        self.last_address: tuple[str, int] | None = None
        """Source address of the datagram that the last message returned came in."""
        self._waiting: deque = deque()
        super().__init__(self.sock.fileno(), url, source_system=source_system,
                         source_component=source_component)

    # -- the address lock ------------------------------------------------------------------
    def lock(self, address: tuple[str, int]) -> None:
        """Send only to `address` and read only what comes from it (udpout: keeps its
        destination)."""
        if self.listening:
            self.peer = address

    def release(self) -> None:
        """Undo `lock`: read every address again and send nothing until the next lock."""
        if self.listening:
            self.peer = None

    # -- pymavlink's transport interface ---------------------------------------------------------
    def recv_msg(self):
        """The next message (BAD_DATA for bytes that do not parse), or None when no datagram
        from an address we read is waiting."""
        if self._waiting:
            return self._waiting.popleft()
        for _ in range(DROPS_PER_READ):
            try:
                data, address = self.sock.recvfrom(DATAGRAM_MAX_BYTES)
            except (BlockingIOError, InterruptedError):
                return None
            except ConnectionRefusedError:      # an earlier datagram found no listener
                continue
            if self.peer is not None and address != self.peer:
                self.foreign_datagrams += 1
                continue
            self.last_address = address
            self._waiting.extend(self.parse_datagram(data))
            if self._waiting:
                return self._waiting.popleft()
        return None

    def parse_datagram(self, data: bytes) -> list:
        """Every message in one datagram, in order. What does not parse (pymavlink's robust
        parsing, which mavfile turns on) and a frame the datagram ends inside come as
        BAD_DATA; the parser keeps no bytes afterwards."""
        parser = self.mav
        self._reset_parser()
        out = []
        m = parser.parse_char(data)
        while m is not None:
            out.append(m)
            m = parser.parse_char(b'')
        rest = parser.buf[parser.buf_index:]
        if rest:
            out.append(mavlink.MAVLink_bad_data(rest, 'truncated frame'))
        self._reset_parser()
        for m in out:
            self.post_message(m)
        return out

    def _reset_parser(self) -> None:
        parser = self.mav
        parser.buf, parser.buf_index = bytearray(), 0
        parser.expected_length = mavlink.HEADER_LEN_V1 + 2
        parser.have_prefix_error = False

    def write(self, buf) -> None:
        if self.peer is None:
            return                              # not locked: nobody to talk to yet
        try:
            self.sock.sendto(buf, self.peer)
        except OSError:
            self.send_errors += 1

    def close(self) -> None:
        self.sock.close()


def connect(url: str, source_system: int, source_component: int):
    """The bridge's connection: a `UdpLink` for udpin:, udp: and udpout: (and a bare
    HOST:PORT, which pymavlink reads as udp:), pymavlink's for tcp: and serial devices
    (`mav.connect`). Broadcast and multicast links are refused (every listener would receive
    the setpoints). ValueError names the URL."""
    if url.startswith(REFUSED_SCHEMES):
        raise ValueError(f'url {url!r}: broadcast and multicast links send the setpoints to '
                         'every listener; use udpin: or udpout:')
    if BARE_ADDRESS.fullmatch(url):
        url = LISTEN_SCHEMES[0] + url
    if url.startswith((*LISTEN_SCHEMES, SEND_SCHEME)):
        return UdpLink(url, source_system, source_component)
    return mav.connect(url, source_system, source_component)


__all__ = ['UdpLink', 'connect']
