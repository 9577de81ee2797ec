"""Rosbag2 bags of cbf_transport without rclpy: typestore, crash-safe writer, repair, numpy reader.

Typestore
    :func:`make_typestore` is ROS 2 Jazzy's store plus this project's messages, registered from
    the ``.msg`` files (installed share dir on ``AMENT_PREFIX_PATH``, else the source tree). The
    definitions are written into every bag, so any rosbag2 reader (rosbags ``AnyReader``, the
    ``mcap`` reader with ``mcap_ros2``'s decoder, ``ros2 bag``) decodes it without this workspace.

Crash safety (the flush interval)
    rosbags' storages only become readable on ``close()``: sqlite3 commits on close, MCAP keeps
    its open chunk in memory and writes its summary on close. :class:`BagWriter` therefore writes
    the bag as a rosbag2 *split* bag (as ``ros2 bag record --max-bag-duration`` does): messages go
    into an open segment ``<bag>/.open_<k>/``; every ``flush_interval`` seconds (wall clock) the
    segment is closed with rosbags, renamed atomically to ``<bag>/<name>_<k>.mcap`` (or ``.db3``),
    and ``metadata.yaml`` is rewritten atomically (temp file + rename) to list every closed
    segment with its counts. A process killed at any instant (SIGKILL included) leaves a bag
    that opens and holds every message written before the last flush; at most the last
    ``flush_interval`` seconds are lost. On a clean :meth:`BagWriter.close` the last segment is
    flushed and, by default, the segments are merged into one file ``<name>.mcap`` (the
    metadata switches to it atomically; a kill during the merge leaves the split bag intact).
    :func:`repair_bag` (CLI: ``python -m cbf_transport_recording.bag repair BAG``) rebuilds
    ``metadata.yaml`` from the complete files should a kill hit between the rename and the
    metadata rewrite, and removes the incomplete open segment.

Reading
    :func:`load_run` turns a bag into numpy arrays per topic and flattened field name
    (``run['/team/state']['payload_position.x']``), with ``t`` (header stamp, s) and ``stamp_ns``.

The parts: ``bag_types.py`` (the typestore), ``bag_writer.py`` (writer, merge, repair),
``bag_reader.py`` (arrays); this module is their public face and the CLI.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .bag_reader import Run, TopicData, bag_counts, load_run  # noqa: F401  (the public API)
from .bag_types import (  # noqa: F401  (the public API)
    CUSTOM_TYPES,
    DEFAULT_FLUSH_INTERVAL,
    EXTENSIONS,
    MSG_PACKAGE,
    REPAIR_HINT,
    STORAGES,
    BagError,
    find_msg_dir,
    load_metadata,  # noqa: F401
    make_typestore,
    register_msg_dir,
)
from .bag_writer import BagWriter, bag_problems, counts_path, repair_bag  # noqa: F401

# --------------------------------------------------------------------------------------------
# CLI


def main(argv: list[str] | None = None) -> int:
    """``python -m cbf_transport_recording.bag {info,repair} BAG``."""
    ap = argparse.ArgumentParser(prog='python -m cbf_transport_recording.bag',
                                 description='Inspect or repair a cbf_transport bag.')
    sub = ap.add_subparsers(dest='cmd', required=True)
    sub.add_parser('info', help='topics, types and counts').add_argument('bag')
    sub.add_parser('repair', help='rebuild metadata.yaml after a killed writer').add_argument('bag')
    args = ap.parse_args(argv)
    try:
        if args.cmd == 'repair':
            print(json.dumps(repair_bag(args.bag), indent=2))
            return 0
        meta = load_metadata(Path(args.bag))
        print(f'bag: {args.bag}  storage: {meta["storage_identifier"]}  '
              f'files: {len(meta["relative_file_paths"])}  messages: {meta["message_count"]}')
        for t in meta.get('topics_with_message_count') or []:
            tm = t['topic_metadata']
            print(f'  {tm["name"]:<32} {tm["type"]:<42} {t["message_count"]:>8}')
        for p in bag_problems(args.bag):
            print(f'  warning: {p}')
        return 0
    except BagError as err:
        print(f'error: {err}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())

