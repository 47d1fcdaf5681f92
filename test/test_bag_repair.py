"""Bags that survive a killed writer: the recorder's periodic chunk flush and the reindex of
coni-tracker-analyze (coni_tracker.tools.reindex)."""
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from coni_tracker.tools.reindex import ORIG_SUFFIX, has_summary, needs_reindex, reindex

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STRING = 'std_msgs/msg/String'


def _flush_chunk():
    pytest.importorskip('rclpy')            # recorder.py is a ROS node module
    from coni_tracker.tools.recorder import flush_chunk
    return flush_chunk


def _string(text: str) -> bytes:
    return bytes(TYPESTORE.serialize_cdr(TYPESTORE.types[STRING](data=text), STRING))


def _messages(bag: Path) -> list[tuple[str, int, str]]:
    """(topic, log time, text) of every message of `bag`, in log order, read by rosbags."""
    with AnyReader([bag]) as reader:
        return [(conn.topic, t, reader.deserialize(raw, conn.msgtype).data)
                for conn, t, raw in reader.messages()]


def _pending_writer(bag: Path, n: int, flush_every: int) -> Writer:
    """An open rosbags writer of `bag` with `n` messages on two topics, a chunk closed after
    each `flush_every` (recorder.flush_chunk)."""
    flush_chunk = _flush_chunk()
    writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = [writer.add_connection(topic, STRING, typestore=TYPESTORE) for topic in ('/a', '/b')]
    for i in range(n):
        writer.write(conns[i % 2], 1_000_000_000 + i * 10_000_000, _string(f'm{i}'))
        if (i + 1) % flush_every == 0:
            flush_chunk(writer)
    return writer


def _expected(n: int) -> list[tuple[str, int, str]]:
    return [('/a' if i % 2 == 0 else '/b', 1_000_000_000 + i * 10_000_000, f'm{i}')
            for i in range(n)]


@pytest.fixture(scope='module')
def complete_mcap(tmp_path_factory) -> tuple[bytes, int]:
    """The MCAP file of a closed bag of 60 messages in 12 chunks, and the offset where its
    last chunk ends."""
    from mcap.reader import make_reader
    bag = tmp_path_factory.mktemp('complete') / 'bag'
    _pending_writer(bag, 60, flush_every=5).close()
    with (bag / 'bag.mcap').open('rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) == 12
    return (bag / 'bag.mcap').read_bytes(), chunks[-1].chunk_start_offset + chunks[-1].chunk_length


def test_flush_chunk_writes_the_pending_messages_to_the_file(tmp_path):
    """flush_chunk relies on rosbags' MCAP storage internals: its messages are in the file
    (readable before the writer closes) and the closed bag still holds each message once."""
    bag = tmp_path / 'bag'
    writer = _pending_writer(bag, 7, flush_every=7)
    on_disk = tmp_path / 'copy'
    on_disk.mkdir()
    (on_disk / 'bag.mcap').write_bytes((bag / 'bag.mcap').read_bytes())
    assert needs_reindex(on_disk)
    assert reindex(on_disk).messages == 7
    assert _messages(on_disk) == _expected(7)
    _flush_chunk()(writer)                  # nothing pending: no empty chunk
    writer.close()
    assert has_summary(bag / 'bag.mcap') and not needs_reindex(bag)
    assert _messages(bag) == _expected(7)


def test_a_closed_bag_needs_no_reindex_and_reindexes_to_the_same_messages(tmp_path,
                                                                           complete_mcap):
    data, _ = complete_mcap
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'bag.mcap').write_bytes(data)
    assert needs_reindex(bag)               # no metadata.yaml
    done = reindex(bag)
    assert (done.messages, done.topics) == (60, 2)
    assert not needs_reindex(bag)
    assert (bag / f'bag.mcap{ORIG_SUFFIX}').read_bytes() == data
    assert _messages(bag) == _expected(60)
    with pytest.raises(ValueError, match='exists'):     # the kept original is never replaced
        reindex(bag)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0.0, 1.0))
def test_a_truncated_file_reindexes_to_a_prefix_of_its_messages(tmp_path_factory, complete_mcap,
                                                               cut):
    data, last_chunk_end = complete_mcap
    size = round(cut * len(data))
    bag = tmp_path_factory.mktemp('cut') / 'bag'
    bag.mkdir()
    (bag / 'bag.mcap').write_bytes(data[:size])
    done = reindex(bag)
    kept = _messages(bag)
    assert len(kept) == done.messages
    assert kept == _expected(60)[:len(kept)]
    assert (len(kept) == 60) == (size >= last_chunk_end)    # only a chunk cut short is lost


def test_analyze_reports_an_unreadable_file_in_one_line(tmp_path):
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'bag.mcap').write_bytes(b'not an mcap file at all')
    proc = subprocess.run([sys.executable, '-m', 'coni_tracker.tools.analyze', str(bag)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.count('\n') == 1 and 'error' in proc.stderr, proc.stderr
    assert sorted(p.name for p in bag.iterdir()) == ['bag.mcap']      # left as it was


RECORD_TICKS = """
import sys, time
import rclpy
from std_msgs.msg import String
from coni_tracker.nodes.process import make_executor, spin_for
from coni_tracker.tools.recorder import BagRecorder
rclpy.init()
ticker = rclpy.create_node('ticker')
pub = ticker.create_publisher(String, '/ticks', 10)
count = iter(range(10**9))
ticker.create_timer(0.05, lambda: pub.publish(String(data=f'{next(count)} {time.time()!r}')))
recorder = BagRecorder(sys.argv[1])
executor = make_executor()
executor.add_node(ticker)
executor.add_node(recorder)
while not recorder.subscribed(['/ticks']):
    spin_for(executor, 0.1)
print('recording', flush=True)
while True:
    spin_for(executor, 1.0)
"""

KILL_AFTER = 3.0    # [s] of recording
LOST_AT_MOST = 1.5  # [s] before the kill: the flush period (0.5 s) and a busy machine's delays


def test_a_killed_recorder_leaves_all_but_its_last_second(tmp_path):
    pytest.importorskip('rclpy')
    import ros_support
    ros_support.isolate()
    bag = tmp_path / 'bag'
    proc = subprocess.Popen([sys.executable, '-c', RECORD_TICKS, str(bag)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 60.0)
        assert ready and proc.stdout.readline().strip() == 'recording'
        time.sleep(KILL_AFTER)
        killed_at = time.time()
        proc.kill()
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (bag / 'metadata.yaml').exists()
    analyze = subprocess.run([sys.executable, '-m', 'coni_tracker.tools.analyze', '--reindex',
                              str(bag)], capture_output=True, text=True, timeout=60)
    assert analyze.returncode == 0, analyze.stderr
    assert analyze.stderr.startswith(f'coni-tracker-analyze: reindexed {bag}: kept ')
    assert f'bag.mcap{ORIG_SUFFIX}' in analyze.stderr
    ticks = [text.split() for topic, _, text in _messages(bag) if topic == '/ticks']
    assert ticks, 'no message recovered'
    numbers = [int(n) for n, _ in ticks]
    assert numbers == list(range(numbers[0], numbers[0] + len(numbers)))    # a gapless run
    assert float(ticks[-1][1]) > killed_at - LOST_AT_MOST
