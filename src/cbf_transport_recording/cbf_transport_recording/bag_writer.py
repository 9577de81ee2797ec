"""The crash-safe bag writer, its merge on close, and the repair of a bag whose writer was
killed (no rclpy); see ``bag.py`` for how the flush interval bounds what a kill can lose."""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
)
from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys.store import Typestore

from .bag_types import (
    _KEY,
    _MERGE_DIR,
    _OPEN_PREFIX,
    COUNTS_FILE,
    DEFAULT_FLUSH_INTERVAL,
    EXTENSIONS,
    STORAGES,
    BagError,
    load_metadata,
    make_typestore,
)

# --------------------------------------------------------------------------------------------
# metadata


@dataclasses.dataclass
class _Segment:
    name: str                      # file name inside the bag directory
    start: int = 2**63 - 1         # first timestamp [ns]
    end: int = 0                   # last timestamp [ns]
    counts: dict[str, int] = dataclasses.field(default_factory=dict)   # topic -> messages

    @property
    def count(self) -> int:
        return sum(self.counts.values())


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', encoding='utf8') as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _q(v: str) -> str:
    """A YAML single-quoted scalar."""
    return "'" + str(v).replace("'", "''") + "'"


def _metadata_text(storage: str, segments: list[_Segment],
                   topics: Mapping[str, tuple[str, str]], custom: Mapping[str, str]) -> str:
    """metadata.yaml text of rosbag2 version 9 listing ``segments``.

    Emitted by hand (block style, every string single-quoted): it is rewritten at every flush,
    and ruamel takes ~2 ms per listed file, which a long recording cannot afford.
    """
    start = min((s.start for s in segments if s.count), default=0)
    end = max((s.end for s in segments if s.count), default=0)
    totals = {t: sum(s.counts.get(t, 0) for s in segments) for t in topics}
    lines = [
        'rosbag2_bagfile_information:',
        '  version: 9',
        f'  storage_identifier: {_q(storage)}',
        '  relative_file_paths:' + ('' if segments else ' []'),
        *[f'  - {_q(s.name)}' for s in segments],
        f'  duration:\n    nanoseconds: {max(0, end - start)}',
        f'  starting_time:\n    nanoseconds_since_epoch: {start}',
        f'  message_count: {sum(totals.values())}',
        '  topics_with_message_count:' + ('' if topics else ' []'),
    ]
    for name, (msgtype, digest) in topics.items():
        lines += [
            '  - topic_metadata:',
            f'      name: {_q(name)}',
            f'      type: {_q(msgtype)}',
            "      serialization_format: 'cdr'",
            '      offered_qos_profiles: []',
            f'      type_description_hash: {_q(digest)}',
            f'    message_count: {totals[name]}',
        ]
    lines += ["  compression_format: ''", "  compression_mode: ''",
              '  files:' + ('' if segments else ' []')]
    for s in segments:
        lines += [
            f'  - path: {_q(s.name)}',
            f'    starting_time:\n      nanoseconds_since_epoch: {s.start if s.count else 0}',
            f'    duration:\n      nanoseconds: {max(0, s.end - s.start) if s.count else 0}',
            f'    message_count: {s.count}',
        ]
    lines.append('  custom_data:' + ('' if custom else ' null'))
    lines += [f'    {_q(k)}: {_q(v)}' for k, v in custom.items()]
    lines.append("  ros_distro: 'jazzy'")
    return '\n'.join(lines) + '\n'


def _write_metadata(bag: Path, storage: str, segments: list[_Segment],
                    topics: Mapping[str, tuple[str, str]], custom: Mapping[str, str]) -> None:
    """Atomically replace ``bag/metadata.yaml`` (temp file, fsync, rename)."""
    _atomic_write(bag / 'metadata.yaml', _metadata_text(storage, segments, topics, custom))
    _fsync_dir(bag)


class _SegmentWriter(Writer):
    """rosbags' Writer for one storage file, without its per-call ruamel YAML dumps.

    ``Writer.add_connection`` dumps the QoS list with ruamel (~5 ms a topic) and
    ``Writer.close`` dumps the metadata twice (~100 ms): together ~0.2-0.4 s per segment, which
    would stall the recorder at every flush. Connections here come with their definition and
    hash precomputed (once per type), no QoS profiles, and the storage gets this module's
    metadata text; the storage plugins themselves are rosbags' (pinned at 0.11.9). The
    bag-level metadata.yaml is BagWriter's job, so none is written into the segment directory.
    """

    def add_connection_fast(self, topic: str, msgtype: str, msgdef: str, rihs01: str):
        assert self.storage is not None
        conn = Connection(
            id=len(self.connections) + 1, topic=topic, msgtype=msgtype,
            msgdef=MessageDefinition(MessageDefinitionFormat.MSG, msgdef), digest=rihs01,
            msgcount=0, ext=ConnectionExtRosbag2(serialization_format='cdr',
                                                 offered_qos_profiles=[]),
            owner=self)
        if msgtype not in self.added_types:
            self.storage.add_msgtype(conn)
            self.added_types.add(msgtype)
        self.storage.add_connection(conn, '[]')
        self.connections.append(conn)
        self.counts[conn.id] = 0
        return conn

    def close_fast(self, segment: _Segment, topics: Mapping[str, tuple[str, str]]) -> None:
        assert self.storage is not None
        text = _metadata_text(self.storage_plugin.name.lower(), [segment], topics, {})
        inner = '\n'.join(line[2:] for line in text.splitlines()[1:])
        self.storage.close(self.version, inner)
        self.storage = None


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# --------------------------------------------------------------------------------------------
# writer


class BagWriter:
    """Crash-safe rosbag2 writer taking raw CDR bytes per topic (see the module docstring).

    ``BagWriter(path, storage='mcap', flush_interval=1.0)``; ``add_topic(topic, msgtype)`` for
    every topic (before or during writing); ``write(topic, cdr_bytes, timestamp_ns=None)``;
    ``maybe_flush()`` from a timer (or rely on ``write`` calling it); ``close()``. Use it as a
    context manager. ``flush_interval`` is wall-clock seconds between segment closes: the most
    a SIGKILL can lose. ``merge_on_close`` merges the segments into one file on a clean close.
    Raw bytes must be exact CDR (record from ``raw=True`` subscriptions or serialize with the
    typestore; ``rclpy.serialization.serialize_message`` may append padding rosbags rejects).
    """

    def __init__(self, path: Path | str, *, storage: str = 'mcap',
                 flush_interval: float = DEFAULT_FLUSH_INTERVAL,
                 typestore: Typestore | None = None, merge_on_close: bool = True,
                 custom_data: Mapping[str, str] | None = None) -> None:
        if storage not in STORAGES:
            raise BagError(f'storage {storage!r} of bag {path} is not one of {sorted(STORAGES)}')
        if not (flush_interval > 0 and np.isfinite(flush_interval)):
            raise BagError(f'flush_interval of bag {path} must be a positive number of seconds, '
                           f'got {flush_interval!r}')
        self.path = Path(path)
        self.storage = storage
        self.flush_interval = float(flush_interval)
        self.merge_on_close = merge_on_close
        self.typestore = typestore or make_typestore()
        self._ext = EXTENSIONS[storage]
        self._topics: dict[str, tuple[str, str]] = {}      # topic -> (msgtype, rihs01)
        self._msgdefs: dict[str, str] = {}                 # msgtype -> definition text
        self._listed: dict[str, tuple[str, str]] = {}      # topics defined in closed segments
        self._segments: list[_Segment] = []
        self._writer: Writer | None = None
        self._conns: dict[str, Any] = {}
        self._seg: _Segment | None = None
        self._index = 0
        self._last_flush = time.monotonic()
        self._written: dict[str, int] = {}
        self._custom = {f'{_KEY}flush_interval': repr(self.flush_interval),
                        f'{_KEY}clean_close': 'false', **(custom_data or {})}
        self.flushes = 0
        self.closed = False
        if self.path.exists():
            raise BagError(f'bag path {self.path} exists already; choose a new path or remove it')
        try:
            self.path.mkdir(parents=True)
        except OSError as err:
            raise BagError(f'cannot create bag directory {self.path}: {err}') from None
        _write_metadata(self.path, storage, [], {}, self._custom)

    # -- topics and messages
    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare ``topic`` of type ``msgtype`` (``pkg/msg/Name``, known to the typestore)."""
        if topic in self._topics:
            if self._topics[topic][0] != msgtype:
                raise BagError(f'topic {topic} of bag {self.path} is already '
                               f'{self._topics[topic][0]}, not {msgtype}')
            return
        if msgtype not in self.typestore.fielddefs:
            raise BagError(f'message type {msgtype} of topic {topic} is unknown to the bag '
                           f'typestore; register its .msg file (bag.register_msg_dir)')
        self._topics[topic] = (msgtype, self.typestore.hash_rihs01(msgtype))
        if msgtype not in self._msgdefs:
            msgdef, _ = self.typestore.generate_msgdef(msgtype, ros_version=2)
            self._msgdefs[msgtype] = msgdef
        self._written[topic] = 0
        if self._writer is not None:
            self._add_connection(topic)

    @property
    def topics(self) -> dict[str, str]:
        return {t: m for t, (m, _) in self._topics.items()}

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic (including those not flushed yet)."""
        return dict(self._written)

    @property
    def flushed_counts(self) -> dict[str, int]:
        """Messages per topic in closed segments: what a crash now would leave."""
        return {t: sum(s.counts.get(t, 0) for s in self._segments) for t in self._topics}

    def write(self, topic: str, data: bytes | memoryview, timestamp_ns: int | None = None) -> None:
        """Write one message's raw CDR bytes; stamps it with the wall clock unless given."""
        if self.closed:
            raise BagError(f'bag {self.path} is closed')
        if topic not in self._topics:
            raise BagError(f'topic {topic} was not added to bag {self.path} (add_topic first)')
        if self._writer is None:
            self._open_segment()
        ts = time.time_ns() if timestamp_ns is None else int(timestamp_ns)
        assert self._seg is not None and self._writer is not None
        self._writer.write(self._conns[topic], ts, data)
        seg = self._seg
        seg.counts[topic] = seg.counts.get(topic, 0) + 1
        seg.start = min(seg.start, ts)
        seg.end = max(seg.end, ts)
        self._written[topic] += 1
        self.maybe_flush()

    def maybe_flush(self) -> bool:
        """Flush if ``flush_interval`` has passed since the last flush; True if it flushed."""
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Close the open segment and publish it in metadata.yaml (no-op when it is empty)."""
        self._last_flush = time.monotonic()
        if self._writer is None or self._seg is None:
            return
        writer, seg = self._writer, self._seg
        self._writer, self._seg, self._conns = None, None, {}
        open_dir = writer.path
        writer.close_fast(seg, self._topics)
        src = open_dir / f'{open_dir.name}{self._ext}'
        os.replace(src, self.path / seg.name)          # atomic; the kill window ends here...
        self._segments.append(seg)
        for t in self._topics:                          # every topic had a connection in seg
            self._listed.setdefault(t, self._topics[t])
        _write_metadata(self.path, self.storage, self._segments, self._listed, self._custom)
        shutil.rmtree(open_dir, ignore_errors=True)     # ...and here (repair_bag covers it)
        self.flushes += 1

    def close(self) -> None:
        """Flush, merge the segments into one file (``merge_on_close``), mark the bag clean."""
        if self.closed:
            return
        self.flush()
        if not self._segments:                          # an empty bag still lists its topics
            if self._topics:
                self._open_segment()
                self.flush()
        self.closed = True
        self._custom[f'{_KEY}clean_close'] = 'true'
        if self.merge_on_close and len(self._segments) > 1:
            self._merge()
        elif self.merge_on_close and len(self._segments) == 1:
            self._rename_single()
        else:
            _write_metadata(self.path, self.storage, self._segments, self._listed, self._custom)

    def _rename_single(self) -> None:
        """A bag of one segment gets the merged bag's name ``<name><ext>`` too (a clean close
        always gives the same file name, however many flushes the run took); a kill between the
        rename and the metadata rewrite is repaired as one during a merge."""
        seg = self._segments[0]
        name = f'{self.path.name}{self._ext}'
        if seg.name != name:
            os.replace(self.path / seg.name, self.path / name)
            self._segments = [dataclasses.replace(seg, name=name)]
        self._custom[f'{_KEY}merged'] = 'true'
        _write_metadata(self.path, self.storage, self._segments, self._listed, self._custom)

    def abort(self) -> None:
        """Drop the open segment (as a crash would) and stop; closed segments stay readable."""
        if self._writer is not None:
            try:
                self._writer.abort()
            except Exception:  # noqa: BLE001
                pass
            shutil.rmtree(self._writer.path, ignore_errors=True)
        self._writer, self._seg, self.closed = None, None, True

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type, *_) -> None:
        if exc_type is None or exc_type in (KeyboardInterrupt, SystemExit):
            self.close()
        else:
            self.abort()

    # -- internals
    def _open_segment(self) -> None:
        open_dir = self.path / f'{_OPEN_PREFIX}{self._index}'
        if open_dir.exists():
            shutil.rmtree(open_dir)
        self._seg = _Segment(f'{self.path.name}_{self._index}{self._ext}')
        self._index += 1
        self._writer = _SegmentWriter(open_dir, version=9, storage_plugin=STORAGES[self.storage])
        self._writer.open()
        self._conns = {}
        for topic in self._topics:
            self._add_connection(topic)

    def _add_connection(self, topic: str) -> None:
        assert self._writer is not None
        msgtype, rihs01 = self._topics[topic]
        self._conns[topic] = self._writer.add_connection_fast(topic, msgtype,
                                                              self._msgdefs[msgtype], rihs01)

    def _merge(self) -> None:
        """Merge the closed segments into ``<name><ext>``; the switch is one atomic rename of
        metadata.yaml, so a kill at any point leaves a readable bag."""
        merge_dir = self.path / _MERGE_DIR
        shutil.rmtree(merge_dir, ignore_errors=True)
        merged = _Segment(f'{self.path.name}{self._ext}')
        writer = _SegmentWriter(merge_dir, version=9, storage_plugin=STORAGES[self.storage])
        writer.open()
        conns = {t: writer.add_connection_fast(t, m, self._msgdefs[m], h)
                 for t, (m, h) in self._listed.items()}
        for seg in self._segments:            # one file open at a time, in time order
            with Reader(self.path / seg.name) as reader:
                for conn, ts, data in reader.messages():
                    writer.write(conns[conn.topic], ts, data)
                    merged.counts[conn.topic] = merged.counts.get(conn.topic, 0) + 1
                    merged.start = min(merged.start, ts)
                    merged.end = max(merged.end, ts)
        writer.close_fast(merged, self._listed)
        if merged.counts != {t: c for t, c in self.flushed_counts.items() if c}:
            shutil.rmtree(merge_dir, ignore_errors=True)   # keep the split bag: it is complete
            _write_metadata(self.path, self.storage, self._segments, self._listed, self._custom)
            return
        os.replace(merge_dir / f'{_MERGE_DIR}{self._ext}', self.path / merged.name)
        old = self._segments
        self._segments = [merged]
        self._custom[f'{_KEY}merged'] = 'true'
        _write_metadata(self.path, self.storage, self._segments, self._listed, self._custom)
        for s in old:
            (self.path / s.name).unlink(missing_ok=True)
        shutil.rmtree(merge_dir, ignore_errors=True)


def counts_path(bag_path: Path | str) -> Path:
    """Where the recorder writes its per-topic counts: ``<bag>/counts.json``."""
    return Path(bag_path) / COUNTS_FILE


# --------------------------------------------------------------------------------------------
# repair and inspection


def _scan_storage_file(path: Path) -> tuple[_Segment, dict[str, tuple[str, str]]]:
    """Open one storage file, count its messages per topic; raises on an incomplete file."""
    seg = _Segment(path.name)
    topics: dict[str, tuple[str, str]] = {}
    with Reader(path) as reader:
        for c in reader.connections:
            topics.setdefault(c.topic, (c.msgtype, c.digest))
        for conn, ts, _ in reader.messages():
            seg.counts[conn.topic] = seg.counts.get(conn.topic, 0) + 1
            seg.start = min(seg.start, ts)
            seg.end = max(seg.end, ts)
    return seg, topics


def repair_bag(path: Path | str) -> dict[str, Any]:
    """Make a bag left by a killed writer consistent; returns what was done.

    Rebuilds metadata.yaml from the complete storage files in the directory (the merged file
    ``<name><ext>`` if metadata says the merge finished, else the segments ``<name>_<k><ext>``),
    removes the incomplete open segment (its messages were never flushed) and any incomplete
    merge, and moves unreadable files aside as ``*.corrupt``.
    """
    bag = Path(path)
    if not bag.is_dir():
        raise BagError(f'bag {bag} is not a directory; give the bag directory written by the '
                       f'recorder')
    report: dict[str, Any] = {'bag': str(bag), 'removed': [], 'corrupt': [], 'files': []}
    try:
        meta = load_metadata(bag)
    except BagError:
        meta = {}
    custom = dict(meta.get('custom_data') or {})
    listed = list(meta.get('relative_file_paths') or [])
    for p in sorted(bag.iterdir()):
        if p.is_dir() and (p.name.startswith(_OPEN_PREFIX) or p.name == _MERGE_DIR):
            shutil.rmtree(p, ignore_errors=True)
            report['removed'].append(p.name)
    storage = meta.get('storage_identifier')
    exts = [EXTENSIONS[storage]] if storage in EXTENSIONS else list(EXTENSIONS.values())
    name = bag.name
    seg_re = re.compile(rf'^{re.escape(name)}_(\d+)({"|".join(map(re.escape, exts))})$')
    segs = sorted(((int(m.group(1)), p) for p in bag.iterdir()
                   if p.is_file() and (m := seg_re.match(p.name))), key=lambda x: x[0])
    merged = [bag / f'{name}{e}' for e in exts if (bag / f'{name}{e}').is_file()]
    use_merged = bool(merged) and custom.get(f'{_KEY}merged') == 'true' \
        and merged[0].name in listed
    files = [merged[0]] if use_merged else [p for _, p in segs]
    for p in (([p for _, p in segs] if use_merged else merged)):
        p.unlink()
        report['removed'].append(p.name)
    segments: list[_Segment] = []
    topics: dict[str, tuple[str, str]] = {}
    for p in files:
        try:
            seg, tps = _scan_storage_file(p)
        except Exception as err:  # noqa: BLE001
            p.rename(p.with_name(p.name + '.corrupt'))
            report['corrupt'].append(f'{p.name}: {err}')
            continue
        segments.append(seg)
        for t, v in tps.items():
            topics.setdefault(t, v)
        report['files'].append(p.name)
    if storage not in EXTENSIONS:
        storage = next((s for s, e in EXTENSIONS.items() if files and files[0].suffix == e),
                       'mcap')
    custom.setdefault(f'{_KEY}clean_close', 'false')
    custom[f'{_KEY}repaired'] = 'true'
    _write_metadata(bag, storage, segments, topics, custom)
    report['counts'] = {t: sum(s.counts.get(t, 0) for s in segments) for t in topics}
    return report


def bag_problems(path: Path | str) -> list[str]:
    """Signs that a bag was not closed cleanly (empty list for a clean bag)."""
    bag = Path(path)
    out = []
    if not bag.is_dir():
        return out
    for p in bag.iterdir():
        if p.name.startswith(_OPEN_PREFIX):
            out.append(f'{p.name}: open segment of a writer that did not close (its messages '
                       f'after the last flush are lost)')
    try:
        meta = load_metadata(bag)
    except BagError as err:
        return out + [str(err)]
    if (meta.get('custom_data') or {}).get(f'{_KEY}clean_close') == 'false':
        out.append('the writer did not close the bag cleanly')
    return out


