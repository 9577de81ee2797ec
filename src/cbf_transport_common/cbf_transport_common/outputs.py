"""Output folders of the project's commands (no rclpy): a command run twice with the same
``--out`` does not fail, and loses nothing of the earlier run.

:func:`prepare_output` makes the folder; if it exists and holds something, the earlier contents
are moved aside to ``<out>.previous`` first (replacing an older ``.previous``), and the command
says so. Every command that writes a folder (``cbf_launch``, ``cbf_paper``, ``cbf_results``,
``cbf_link_faults``, the studies, ``cbf_analyze``) goes through it.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path


def prepare_output(out: Path | str, quiet: bool = False) -> Path:
    """``out`` as an empty folder (created); earlier contents moved to ``<out>.previous``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f'--out {out}: a file of that name exists; name a folder, e.g. out/run1')
    if out.is_dir() and any(out.iterdir()):
        previous = out.with_name(out.name + '.previous')
        if previous.exists():
            shutil.rmtree(previous)
        out.rename(previous)
        if not quiet:
            print(f'[out] {out} held an earlier run: moved it to {previous}', file=sys.stderr, flush=True)
    out.mkdir(parents=True, exist_ok=True)
    return out
