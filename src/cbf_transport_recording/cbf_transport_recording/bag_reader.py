"""Reading a bag into numpy arrays per topic and flattened field name (no rclpy):
``load_run(path).topics['/team/state']['payload_position.x']``."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator, Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .bag_types import _KEY, _OPEN_PREFIX, EXTENSIONS, REPAIR_HINT, BagError, load_metadata, make_typestore
from .bag_writer import bag_problems

# --------------------------------------------------------------------------------------------
# reader


class TopicData(Mapping[str, np.ndarray]):
    """One topic's messages as arrays: ``data['position.x']`` (N,), flattened dotted names.

    Always present when the topic has messages: ``log_time_ns`` (bag time); with a header (or
    for ``/clock``) also ``stamp_ns`` (int64) and ``t`` (s). Fixed-length arrays and sequences of
    messages of one length per topic become 2-D (N, K) arrays (``pairs.distance``); varying
    lengths give object arrays.
    """

    def __init__(self, topic: str, msgtype: str, fields: dict[str, np.ndarray], count: int):
        self.topic, self.msgtype, self.count = topic, msgtype, count
        self._fields = fields

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return self._fields[key]
        except KeyError:
            if not self.count:
                raise KeyError(f'{self.topic} has no messages in the bag') from None
            raise KeyError(f'{self.topic} ({self.msgtype}) has no field {key!r}; fields: '
                           f'{sorted(self._fields)}') from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields)

    def __len__(self) -> int:
        return len(self._fields)

    def flat(self, field: str) -> np.ndarray:
        """Every value of a field over every message as one 1-D float array (for sequences
        whose length varies between messages, e.g. ``pairs.distance`` after a UAV left)."""
        v = self[field]
        if v.dtype != object:
            return np.asarray(v, dtype=float).ravel()
        parts = [np.atleast_1d(np.asarray(x, dtype=float)).ravel() for x in v]
        return np.concatenate(parts) if parts else np.zeros(0)

    def vec(self, field: str) -> np.ndarray:
        """(N, 3) array of a Vector3/Point field."""
        return np.stack([self[f'{field}.{a}'] for a in 'xyz'], axis=-1).astype(float)

    def quat(self, field: str) -> np.ndarray:
        """(N, 4) array (x, y, z, w) of a Quaternion field."""
        return np.stack([self[f'{field}.{a}'] for a in 'xyzw'], axis=-1).astype(float)

    def __repr__(self) -> str:
        return f'TopicData({self.topic!r}, {self.msgtype}, {self.count} messages)'


@dataclasses.dataclass
class Run:
    """A bag as arrays: ``run[topic]`` is a :class:`TopicData`."""

    path: Path
    storage: str
    topics: dict[str, TopicData]
    msgtypes: dict[str, str]
    counts: dict[str, int]
    custom_data: dict[str, str]
    problems: list[str]

    def __getitem__(self, topic: str) -> TopicData:
        try:
            return self.topics[topic]
        except KeyError:
            raise KeyError(f'bag {self.path} has no topic {topic}; topics: '
                           f'{sorted(self.topics)}') from None

    def __contains__(self, topic: object) -> bool:
        return topic in self.topics

    def get(self, topic: str) -> TopicData | None:
        return self.topics.get(topic)

    @property
    def clean_close(self) -> bool | None:
        v = self.custom_data.get(f'{_KEY}clean_close')
        return None if v is None else v == 'true'


def _is_msg(v: Any) -> bool:
    return hasattr(v, '__msgtype__') and dataclasses.is_dataclass(v)


@lru_cache(maxsize=256)
def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls) if not f.name.startswith('__'))


_EMPTY = np.empty(0)


def _flatten(v: Any, prefix: str, out: dict[str, Any]) -> None:
    if _is_msg(v):
        for name in _field_names(type(v)):
            _flatten(getattr(v, name), f'{prefix}.{name}' if prefix else name, out)
    elif isinstance(v, list):                       # sequence/array of messages (or strings)
        if v and _is_msg(v[0]):
            rows: list[dict[str, Any]] = []
            for item in v:
                d: dict[str, Any] = {}
                _flatten(item, '', d)
                rows.append(d)
            keys: dict[str, None] = {}
            for r in rows:        # a sequence inside an element may be empty in some elements
                keys.update(dict.fromkeys(r))
            for k in keys:
                out[f'{prefix}.{k}'] = _stack([r.get(k, _EMPTY) for r in rows])
        else:
            out[prefix] = np.asarray(v)
    else:
        out[prefix] = v


def _stack(values: list[Any]) -> np.ndarray:
    """One value per message (or per element of a sequence of messages) as an array: (M, ...)
    when every value has one shape, else an object array of M arrays (sequences whose length
    varies, e.g. the points of each marker of a MarkerArray)."""
    if any(isinstance(x, np.ndarray) for x in values):
        arrs = [np.asarray(x) for x in values]
        if len({a.shape for a in arrs}) == 1:
            return np.stack(arrs)
        arr = np.empty(len(arrs), dtype=object)
        for k, a in enumerate(arrs):
            arr[k] = a
        return arr
    return np.asarray(values)


def _topic_arrays(topic: str, msgtype: str, rows: list[dict[str, Any]],
                  log_times: list[int]) -> TopicData:
    keys: dict[str, None] = {}
    for r in rows:
        keys.update(dict.fromkeys(r))
    fields: dict[str, np.ndarray] = {}
    for k in keys:
        fields[k] = _stack([r.get(k, _EMPTY) for r in rows])
    fields['log_time_ns'] = np.asarray(log_times, dtype=np.int64)
    for stamp in ('header.stamp', 'clock'):
        if f'{stamp}.sec' in fields:
            ns = fields[f'{stamp}.sec'].astype(np.int64) * 1_000_000_000 \
                + fields[f'{stamp}.nanosec'].astype(np.int64)
            fields['stamp_ns'] = ns
            fields['t'] = ns * 1e-9
            break
    return TopicData(topic, msgtype, fields, len(rows))


def load_run(bag_path: Path | str, topics: Iterable[str] | None = None) -> Run:
    """Read a bag (directory, or a single .mcap/.db3 file) into arrays per topic and field.

    ``topics`` limits the topics decoded. Messages are decoded with the definitions stored in
    the bag (the project's typestore is the fallback). A missing or unreadable bag raises
    :class:`BagError` naming the path and the fix.
    """
    from rosbags.highlevel import AnyReader  # noqa: PLC0415

    bag = Path(bag_path)
    if not bag.exists():
        raise BagError(f'bag {bag} does not exist; give the directory the recorder wrote '
                       f'(it holds metadata.yaml)')
    if bag.is_dir() and not (bag / 'metadata.yaml').exists():
        if any(p.name.startswith(_OPEN_PREFIX) or p.suffix in EXTENSIONS.values()
               for p in bag.iterdir()):
            raise BagError(f'bag {bag} has no metadata.yaml (writer killed?); run '
                           f'`{REPAIR_HINT.format(path=bag)}`')
        raise BagError(f'{bag} is not a rosbag2 bag (no metadata.yaml); give the bag directory '
                       f'the recorder wrote')
    problems = bag_problems(bag)
    wanted = set(topics) if topics is not None else None
    try:
        try:
            default = make_typestore()
        except BagError:
            default = None
        with AnyReader([bag], default_typestore=default) as reader:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            msgtypes = {c.topic: c.msgtype for c in reader.connections}
            counts = {c.topic: int(c.msgcount) for c in reader.connections}   # from metadata
            rows: dict[str, list[dict[str, Any]]] = {c.topic: [] for c in conns}
            logt: dict[str, list[int]] = {c.topic: [] for c in conns}
            for conn, ts, raw in (reader.messages(connections=conns) if conns else ()):
                msg = reader.deserialize(raw, conn.msgtype)
                d: dict[str, Any] = {}
                _flatten(msg, '', d)
                rows[conn.topic].append(d)
                logt[conn.topic].append(ts)
            custom: dict[str, str] = {}
            storage = bag.suffix.lstrip('.').replace('db3', 'sqlite3')
            if bag.is_dir():
                meta = load_metadata(bag)
                storage = str(meta.get('storage_identifier', ''))
                custom = {str(k): str(v) for k, v in (meta.get('custom_data') or {}).items()}
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001  (rosbags raises several error types)
        raise BagError(f'cannot read bag {bag}: {type(err).__name__}: {err}; if its writer was '
                       f'killed, run `{REPAIR_HINT.format(path=bag)}`') from None
    data = {t: _topic_arrays(t, msgtypes[t], rows[t], logt[t]) for t in rows}
    for t in data:                                   # decoded topics: what was actually read
        counts[t] = data[t].count
    for t in msgtypes:                               # topics not decoded keep an empty entry
        data.setdefault(t, TopicData(t, msgtypes[t], {}, 0))
    return Run(bag, storage, data, msgtypes, counts, custom, problems)


def bag_counts(bag_path: Path | str) -> dict[str, int]:
    """Messages per topic from the bag's metadata (no decoding)."""
    meta = load_metadata(Path(bag_path))
    return {t['topic_metadata']['name']: int(t['message_count'])
            for t in meta.get('topics_with_message_count') or []}


