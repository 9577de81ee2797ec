"""The project's message types for bags (no rclpy): ROS 2 Jazzy's typestore plus the
``.msg`` files of ``cbf_transport_msgs`` (installed share dir on ``AMENT_PREFIX_PATH``, else the
source tree), and the constants the bag writer and reader share."""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

MSG_PACKAGE = 'cbf_transport_msgs'
#: The project's message types, as written in bags.
CUSTOM_TYPES = (
    'cbf_transport_msgs/msg/AllocatorCommand',
    'cbf_transport_msgs/msg/AllocatorStatus',
    'cbf_transport_msgs/msg/PlantStatus',
    'cbf_transport_msgs/msg/SafetyStatus',
    'cbf_transport_msgs/msg/SeparationPair',
    'cbf_transport_msgs/msg/Separations',
    'cbf_transport_msgs/msg/TeamCommand',
    'cbf_transport_msgs/msg/TeamState',
    'cbf_transport_msgs/msg/ThrustCommand',
    'cbf_transport_msgs/msg/UavState',
)
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
EXTENSIONS = {'mcap': '.mcap', 'sqlite3': '.db3'}
DEFAULT_FLUSH_INTERVAL = 1.0
COUNTS_FILE = 'counts.json'
_OPEN_PREFIX = '.open_'
_MERGE_DIR = '.merge'
_KEY = 'cbf_transport.'
REPAIR_HINT = 'python -m cbf_transport_recording.bag repair {path}'


class BagError(RuntimeError):
    """A bag that cannot be written or read; the message names the path and the fix."""


# --------------------------------------------------------------------------------------------
# typestore


def find_msg_dir() -> Path:
    """The directory holding ``cbf_transport_msgs``' ``.msg`` files.

    Searched in order: ``$CBF_TRANSPORT_MSG_DIR``, ``<prefix>/share/cbf_transport_msgs/msg`` for
    every prefix of ``AMENT_PREFIX_PATH``, ``$CBF_TRANSPORT_ROOT/src/cbf_transport_msgs/msg``, and
    the source tree next to this file.
    """
    candidates: list[Path] = []
    if env := os.environ.get('CBF_TRANSPORT_MSG_DIR'):
        candidates.append(Path(env))
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        candidates.append(Path(prefix) / 'share' / MSG_PACKAGE / 'msg')
    if root := os.environ.get('CBF_TRANSPORT_ROOT'):
        candidates.append(Path(root) / 'src' / MSG_PACKAGE / 'msg')
    here = Path(__file__).resolve()
    candidates += [p / MSG_PACKAGE / 'msg' for p in here.parents[:3]]
    candidates += [p / 'src' / MSG_PACKAGE / 'msg' for p in here.parents]
    for c in candidates:
        if c.is_dir() and any(c.glob('*.msg')):
            return c
    raise BagError(
        f'cannot find the {MSG_PACKAGE} .msg files (looked in: '
        f'{", ".join(str(c) for c in candidates[:6])}, ...); source the workspace '
        f'(ros2_ws/cbf run ...) or set CBF_TRANSPORT_MSG_DIR to src/{MSG_PACKAGE}/msg')


def register_msg_dir(typestore: Typestore, msg_dir: Path | str, package: str) -> list[str]:
    """Register every ``msg_dir/*.msg`` as ``package/msg/<stem>`` (all in one call, so nested
    types refer to each other); returns the registered names."""
    types: dict[str, Any] = {}
    for f in sorted(Path(msg_dir).glob('*.msg')):
        types.update(get_types_from_msg(f.read_text(encoding='utf8'), f'{package}/msg/{f.stem}'))
    typestore.register(types)
    return sorted(types)


@lru_cache(maxsize=8)
def _typestore_for(msg_dir: str) -> Typestore:
    store = get_typestore(Stores.ROS2_JAZZY)
    register_msg_dir(store, msg_dir, MSG_PACKAGE)
    missing = [t for t in CUSTOM_TYPES if t not in store.fielddefs]
    if missing:
        raise BagError(f'{msg_dir} lacks the message types {missing}')
    return store


def make_typestore(msg_dir: Path | str | None = None) -> Typestore:
    """ROS 2 Jazzy's typestore plus the project's messages (cached; treat it as read-only)."""
    return _typestore_for(str(Path(msg_dir) if msg_dir else find_msg_dir()))


def _yaml():
    from ruamel.yaml import YAML
    return YAML(typ='safe')


def load_metadata(bag: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of ``bag``'s ``metadata.yaml`` (BagError naming the repair)."""
    meta = bag / 'metadata.yaml'
    try:
        return _yaml().load(meta.read_text(encoding='utf8'))['rosbag2_bagfile_information']
    except Exception as err:  # noqa: BLE001
        raise BagError(f'cannot read {meta}: {err}; run `{REPAIR_HINT.format(path=bag)}` to '
                       f'rebuild it from the bag\'s complete files') from None
