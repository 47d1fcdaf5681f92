"""MAVLink 2 for PX4: the pymavlink dialect, connection strings, signing keys and PX4 modes.

Import `mavutil` and `mavlink` from here, never from pymavlink directly: pymavlink picks the
wire protocol when its dialect is loaded, and PX4's offboard interface needs MAVLink 2.
"""
from __future__ import annotations

import hashlib
import os
import socket
from pathlib import Path

os.environ.setdefault('MAVLINK20', '1')
from pymavlink import mavutil  # after MAVLINK20 is set

mavutil.set_dialect('common')
mavlink = mavutil.mavlink

# PX4 custom modes (px4_custom_mode.h): custom_mode = main << 16 | sub << 24
MAIN_MODES = {1: 'MANUAL', 2: 'ALTCTL', 3: 'POSCTL', 4: 'AUTO', 5: 'ACRO', 6: 'OFFBOARD',
              7: 'STABILIZED', 8: 'RATTITUDE'}
AUTO_SUB_MODES = {1: 'READY', 2: 'TAKEOFF', 3: 'LOITER', 4: 'MISSION', 5: 'RTL', 6: 'LAND',
                  8: 'FOLLOW_TARGET', 9: 'PRECLAND'}
MAIN_OFFBOARD = 6
MAIN_POSCTL = 3
MAIN_AUTO = 4
AUTO_LOITER = 3
AUTO_LAND = 6

SIGNING_KEY_BYTES = 32


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode of a PX4 main/sub mode."""
    return (main & 0xFF) << 16 | (sub & 0xFF) << 24


def px4_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a HEARTBEAT.custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def px4_mode_name(custom_mode: int) -> str:
    """'OFFBOARD', 'AUTO.LOITER', ... ('MODE(m.s)' when unknown)."""
    main, sub = px4_mode(custom_mode)
    name = MAIN_MODES.get(main)
    if name is None:
        return f'MODE({main}.{sub})'
    if main == MAIN_AUTO:
        return f'AUTO.{AUTO_SUB_MODES.get(sub, sub)}'
    return name


def is_armed(base_mode: int) -> bool:
    return bool(base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def connect(url: str, source_system: int, source_component: int):
    """A pymavlink connection; `url` in pymavlink syntax, serial also as 'DEVICE,BAUD'.

    Raises ValueError naming the URL when it cannot be opened.
    """
    device, baud = url, 115200
    if ',' in url and not url.startswith(('udp', 'tcp')):
        device, _, b = url.rpartition(',')
        if not b.isdigit():
            raise ValueError(f'url {url!r}: the baud rate after "," must be an integer')
        baud = int(b)
    try:
        return mavutil.mavlink_connection(device, baud=baud, source_system=source_system,
                                          source_component=source_component,
                                          autoreconnect=True)
    except (OSError, ValueError) as exc:
        raise ValueError(f'url {url!r}: {exc}') from None


def free_udp_port(host: str = '127.0.0.1') -> int:
    """A UDP port that is free on `host` right now (for local links: tests, the demo)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def load_signing_key(path: str | os.PathLike, passphrase: bool = False) -> bytes:
    """The 32-byte MAVLink 2 signing key in a file.

    The file holds the 32 raw bytes or 64 hex digits (surrounding white space allowed); with
    `passphrase`, a passphrase whose SHA-256 is the key instead (the convention of MAVProxy's
    `signing setup`). Anything else, an empty or an unreadable file raise ValueError: a
    corrupt key file must not turn into some other key silently.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f'signing key file {path}: {exc.strerror}') from None
    if not data.strip():
        raise ValueError(f'signing key file {path} is empty')
    if passphrase:
        try:
            text = data.decode('utf-8').strip()
        except UnicodeDecodeError:
            raise ValueError(f'signing key file {path}: the passphrase is not UTF-8 '
                             'text') from None
        if not text.isprintable():
            raise ValueError(f'signing key file {path}: the passphrase holds control '
                             'characters')
        return hashlib.sha256(text.encode()).digest()
    if len(data) == SIGNING_KEY_BYTES:
        return data
    text = data.decode('ascii', errors='replace').strip()
    if len(text) == 2 * SIGNING_KEY_BYTES:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    raise ValueError(f'signing key file {path}: {len(data)} bytes, neither {SIGNING_KEY_BYTES} '
                     f'raw bytes nor {2 * SIGNING_KEY_BYTES} hex digits (a passphrase file '
                     'needs signing_passphrase)')


__all__ = ['AUTO_LAND', 'AUTO_LOITER', 'MAIN_AUTO', 'MAIN_OFFBOARD', 'MAIN_POSCTL', 'connect',
           'free_udp_port', 'is_armed', 'load_signing_key', 'mavlink', 'mavutil',
           'px4_custom_mode', 'px4_mode', 'px4_mode_name']
