"""Rebuild a rosbag2 MCAP bag whose writer was killed, as `ros2 bag reindex` does.

A writer killed without clean-up (SIGKILL, power loss) leaves an MCAP file without summary and
footer, and no metadata.yaml: rosbags and indexed MCAP readers do not open it. `reindex` reads
the file from its start with `mcap`'s stream reader, keeps every complete schema, channel and
message record up to the first truncated record (a chunk cut short is lost whole), and writes
them with rosbags as a complete bag in place: the repaired MCAP file under the original name
and a new metadata.yaml; the original file is kept beside it as NAME.mcap.orig (an existing
metadata.yaml as metadata.yaml.orig).

    coni-tracker-analyze --reindex BAG     # repair only; coni-tracker-analyze BAG repairs
                                           # a bag that needs it, then analyses it
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import EndOfFile
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ORIG_SUFFIX = '.orig'
"""Appended to the name of each file that `reindex` replaces (kept, not deleted)."""
STAGING_DIR = '.reindex'
"""Where in the bag `reindex` writes the repaired bag before moving it in place."""


@dataclass
class Reindexed:
    """What `reindex` kept of a bag."""

    bag: Path
    messages: int
    topics: int
    span: float
    """[s] from the first to the last kept message (log time)."""
    original: Path

    def describe(self) -> str:
        """One line: what was kept and where the original is."""
        return (f'reindexed {self.bag}: kept {self.messages} messages on {self.topics} topics '
                f'over {self.span:.1f} s of log time, the original file as {self.original}')


class _WholeReads:
    """A binary file whose short read raises mcap's EndOfFile, so that the stream reader stops
    at a truncated record instead of returning it cut short."""

    def __init__(self, file):
        self._file = file

    def read(self, size: int) -> bytes:
        data = self._file.read(size)
        if len(data) < size:
            raise EndOfFile()
        return data


def mcap_file(bag: Path) -> Path | None:
    """The MCAP file of the bag directory `bag`, None if it has none (e.g. sqlite3)."""
    files = sorted(Path(bag).glob('*.mcap'))
    if len(files) > 1:
        raise ValueError(f'{bag}: {len(files)} MCAP files; only single-file bags are '
                         'reindexed')
    return files[0] if files else None


def has_summary(path: Path) -> bool:
    """True if the MCAP file `path` ends with a footer that points to a summary section."""
    with Path(path).open('rb') as f:
        size = f.seek(0, 2)
        if size < 2 * len(MCAP0_MAGIC):
            return False
        f.seek(size - len(MCAP0_MAGIC))
        if f.read() != MCAP0_MAGIC:
            return False
        f.seek(0)
        return SeekingReader(f).get_summary() is not None


def needs_reindex(bag: Path) -> bool:
    """True if `bag` is an MCAP bag without metadata.yaml or whose file has no summary."""
    path = mcap_file(bag)
    if path is None:
        return False
    return not (Path(bag) / 'metadata.yaml').exists() or not has_summary(path)


def _write_recovered(src, dst: Path) -> tuple[int, int, float]:
    """Copy every complete record of the MCAP stream `src` to a new bag `dst`: (messages,
    topics, span [s])."""
    schemas: dict[int, Schema] = {}
    connections = {}
    typestore = get_typestore(Stores.EMPTY)
    first = last = None
    count = 0
    writer = Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        for record in StreamReader(_WholeReads(src)).records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel) and record.id not in connections:
                connections[record.id] = _add_connection(writer, typestore, record,
                                                         schemas.get(record.schema_id))
            elif isinstance(record, Message) and record.channel_id in connections:
                writer.write(connections[record.channel_id], record.log_time, record.data)
                first = record.log_time if first is None else min(first, record.log_time)
                last = record.log_time if last is None else max(last, record.log_time)
                count += 1
    except EndOfFile:
        pass                    # the end of the data, or the first truncated record
    finally:
        writer.close()
    span = 1e-9 * (last - first) if count else 0.0
    return count, len({c.topic for c in connections.values()}), span


def _add_connection(writer: Writer, typestore, channel: Channel, schema: Schema | None):
    if schema is None or schema.encoding != 'ros2msg':
        raise ValueError(f'topic {channel.topic}: no ros2msg schema (a rosbag2 MCAP file has '
                         'one for each channel)')
    msgdef = schema.data.decode()
    typestore.register(get_types_from_msg(msgdef, schema.name))
    return writer.add_connection(
        channel.topic, schema.name, msgdef=msgdef, rihs01=typestore.hash_rihs01(schema.name),
        serialization_format=channel.message_encoding,
        offered_qos_profiles=parse_qos(channel.metadata.get('offered_qos_profiles', '')))


def reindex(bag: Path) -> Reindexed:
    """Rebuild the MCAP bag `bag` in place from its file's complete records (module doc)."""
    bag = Path(bag)
    src = mcap_file(bag)
    if src is None:
        raise ValueError(f'{bag}: no MCAP file')
    meta = bag / 'metadata.yaml'
    replaced = [p for p in (src, meta) if p.exists()]
    for path in replaced:
        kept = path.with_name(path.name + ORIG_SUFFIX)
        if kept.exists():
            raise ValueError(f'{kept} exists: a reindex would overwrite it')
    staging = bag / STAGING_DIR
    shutil.rmtree(staging, ignore_errors=True)     # left by an interrupted reindex
    repaired = staging / src.stem                  # rosbags names the file after the directory
    try:
        with src.open('rb') as f:
            messages, topics, span = _write_recovered(f, repaired)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    for path in replaced:
        path.rename(path.with_name(path.name + ORIG_SUFFIX))
    (repaired / src.name).rename(src)
    (repaired / 'metadata.yaml').rename(meta)
    shutil.rmtree(staging)
    return Reindexed(bag, messages, topics, span, src.with_name(src.name + ORIG_SUFFIX))
