"""The bridge's UDP transport: one parse per datagram, the address lock, fuzzed datagrams."""
from __future__ import annotations

import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mavlink_support import LONG_HEADER, Sender, frame, free_port, heartbeat_frame

from coni_tracker.px4 import link, mav

mavlink = mav.mavlink
KEY = bytes(range(32))
HEARTBEAT = heartbeat_frame()
STATUS = frame(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b'ready'))
VALID = [HEARTBEAT, STATUS, frame(mavlink.MAVLink_command_ack_message(400, 0))]


@pytest.fixture
def udp():
    links = []

    def make(url=None, key=None):
        conn = link.connect(url or f'udpin:127.0.0.1:{free_port()}', 1, 191)
        if key is not None:
            conn.setup_signing(key, sign_outgoing=True)
        links.append(conn)
        return conn
    yield make
    for conn in links:
        conn.close()


def kinds(messages) -> list[str]:
    return [m.get_type() for m in messages]


def wait_for(conn, count: int, timeout: float = 2.0) -> list:
    """Up to `count` messages from `conn`, waiting at most `timeout` seconds for them."""
    out, end = [], time.monotonic() + timeout
    while len(out) < count and time.monotonic() < end:
        m = conn.recv_msg()
        if m is None:
            time.sleep(0.002)
        else:
            out.append(m)
    return out


def test_a_truncated_frame_ends_with_its_datagram(udp):
    conn = udp()
    assert kinds(conn.parse_datagram(LONG_HEADER)) == ['BAD_DATA']
    assert conn.parse_datagram(LONG_HEADER)[0].reason == 'truncated frame'
    (m,) = conn.parse_datagram(HEARTBEAT)                   # nothing carried over
    assert m.get_type() == 'HEARTBEAT' and m.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert kinds(conn.parse_datagram(HEARTBEAT + STATUS + HEARTBEAT[:7])) == [
        'HEARTBEAT', 'STATUSTEXT', 'BAD_DATA']


def test_datagrams_are_parsed_one_by_one_over_the_socket(udp):
    conn = udp()
    sender = Sender(conn.sock.getsockname()[1])
    for data in (LONG_HEADER, HEARTBEAT, b'\xfd', STATUS + STATUS):
        sender.send(data)
    assert kinds(wait_for(conn, 5)) == ['BAD_DATA', 'HEARTBEAT', 'BAD_DATA', 'STATUSTEXT',
                                        'STATUSTEXT']
    assert conn.last_address == sender.sock.getsockname()
    sender.close()


def test_the_lock_drops_other_addresses_and_directs_what_is_sent(udp):
    conn = udp()
    port = conn.sock.getsockname()[1]
    autopilot, other = Sender(port), Sender(port)
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                            0, 0, 0)                        # not locked: sent nowhere
    autopilot.send(HEARTBEAT)
    assert kinds(wait_for(conn, 1)) == ['HEARTBEAT']
    conn.lock(conn.last_address)
    for _ in range(5):
        other.send(HEARTBEAT)
    autopilot.send(STATUS)
    assert kinds(wait_for(conn, 1)) == ['STATUSTEXT'] and conn.foreign_datagrams == 5
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                            0, 0, 0)
    time.sleep(0.01)
    assert autopilot.received() == 1 and other.received() == 0
    conn.release()
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                            0, 0, 0)
    other.send(STATUS)
    assert kinds(wait_for(conn, 1)) == ['STATUSTEXT'] and conn.foreign_datagrams == 5
    time.sleep(0.01)
    assert autopilot.received() == 0 and other.received() == 0
    autopilot.close()
    other.close()


def test_udpout_talks_to_its_destination_only(udp):
    autopilot = Sender(free_port())
    conn = udp(f'udpout:127.0.0.1:{autopilot.sock.getsockname()[1]}')
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                            0, 0, 0)
    time.sleep(0.01)
    assert autopilot.received() == 1                        # PX4 learns our address from it
    own = conn.sock.getsockname()[1]
    autopilot.dest = other_dest = ('127.0.0.1', own)
    other = Sender(own)
    other.send(HEARTBEAT)
    autopilot.send(STATUS)
    assert kinds(wait_for(conn, 1)) == ['STATUSTEXT'] and conn.foreign_datagrams == 1
    conn.lock(other_dest)                                   # udpout: keeps its destination
    conn.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                            0, 0, 0)
    time.sleep(0.01)
    assert autopilot.received() == 1 and other.received() == 0
    autopilot.close()
    other.close()


@pytest.mark.parametrize('url', ['udpbcast:127.255.255.255:14550', 'mcast:', 'udpin:nohost',
                                 'udpin:127.0.0.1:99999'])
def test_links_that_would_not_hold_are_refused_naming_the_url(url):
    with pytest.raises(ValueError, match='url'):
        link.connect(url, 1, 191)


def test_a_bare_address_is_a_listening_link(udp):
    conn = udp(f'127.0.0.1:{free_port()}')
    assert isinstance(conn, link.UdpLink) and conn.listening and conn.peer is None


def mutated(data: bytes, flips: list[tuple[int, int]]) -> bytes:
    out = bytearray(data)
    for pos, value in flips:
        out[pos % len(out)] = value
    return bytes(out)


garbage = st.one_of(
    st.binary(min_size=1, max_size=400),
    st.builds(lambda f, n: f[:n], st.sampled_from(VALID), st.integers(1, 40)),
    st.builds(mutated, st.sampled_from(VALID),
              st.lists(st.tuples(st.integers(0, 300), st.integers(0, 255)), min_size=1,
                       max_size=4)),
    st.builds(lambda f, junk: f + junk, st.sampled_from(VALID), st.binary(max_size=40)),
    st.builds(lambda junk: LONG_HEADER + junk, st.binary(max_size=300)),
)


@settings(max_examples=300, deadline=None)
@given(datagrams=st.lists(garbage, min_size=1, max_size=5))
def test_fuzzed_datagrams_never_raise_and_never_reach_the_next_datagram(datagrams):
    conn = link.UdpLink(f'udpin:127.0.0.1:{free_port()}', 1, 191)
    try:
        for data in datagrams:
            messages = conn.parse_datagram(data)
            assert all(m.get_type() for m in messages)
        for valid in VALID:
            (m,) = conn.parse_datagram(valid)
            assert bytes(m.get_msgbuf()) == valid
    finally:
        conn.close()


@settings(max_examples=100, deadline=None)
@given(datagrams=st.lists(garbage, min_size=1, max_size=5))
def test_fuzzed_datagrams_on_a_signed_link(datagrams):
    """Forged or mangled frames are refused (pymavlink passes a frame of an unknown message
    id on as UNKNOWN_<id>, unread by the bridge); a correctly signed frame after them parses."""
    conn = link.UdpLink(f'udpin:127.0.0.1:{free_port()}', 1, 191)
    conn.setup_signing(KEY, sign_outgoing=True)
    signer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    signer.signing.secret_key, signer.signing.sign_outgoing = KEY, True
    signer.signing.timestamp = conn.mav.signing.timestamp
    try:
        for data in datagrams:
            assert all(m.get_type() == 'BAD_DATA' or m.get_type().startswith('UNKNOWN_')
                       for m in conn.parse_datagram(data))
        msg = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR,
                                                mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0, 3)
        (m,) = conn.parse_datagram(bytes(msg.pack(signer)))
        assert m.get_type() == 'HEARTBEAT' and m.get_signed()
    finally:
        conn.close()
