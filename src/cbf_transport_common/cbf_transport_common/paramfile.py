"""ROS parameter files made from checked config sections (no rclpy).

The launcher reads each section of the YAML config with its schema (``schema.py``; so the file is
checked before any node starts), and writes what the reader resolved -- every key explicit,
floats as floats, arrays flattened -- into a ``--params-file`` for the node, which declares the
same keys (``ros.declare_config``).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from .validation import Param, Section


def ros_value(p: Param):
    if p.kind == 'float':
        return float(p.value)
    if p.kind == 'int':
        return int(p.value)
    if p.kind == 'array':
        return [float(x) for x in np.ravel(p.value)]
    if p.kind == 'strings':
        return [str(x) for x in p.value]
    return p.value


def set_dotted(d: dict, key: str, value) -> dict:
    """``d['a']['b']['c'] = value`` for ``key = 'a.b.c'`` (creating the levels); returns ``d``."""
    parts = key.split('.')
    for part in parts[:-1]:
        d = d.setdefault(part, {})
    d[parts[-1]] = value
    return d


def merge(*dicts: dict) -> dict:
    """A new nested dict: each of ``dicts`` in turn merged into the result, mapping into
    mapping, anything else replacing (deep copies: the inputs are never changed)."""
    out: dict = {}
    for d in dicts:
        for k, v in (d or {}).items():
            if isinstance(v, dict) and isinstance(out.get(k), dict):
                out[k] = merge(out[k], v)
            else:
                out[k] = copy.deepcopy(v)
    return out


def trace_to_params(trace: list[Param]) -> dict:
    """Nested ``{section: {key: value}}`` of every value a reader resolved."""
    out: dict = {}
    for p in trace:
        set_dotted(out, p.key, ros_value(p))
    return out


def read_section(reader: Callable[[Section], object], data, where: str, name: str):
    """Run ``reader`` on ``data`` (the section ``name`` of the file ``where``).

    Returns ``(params_object, ros_params)``; raises ConfigError naming file and key.
    """
    sec = Section(data, where, name)
    obj = reader(sec)
    return obj, trace_to_params(sec.trace)


def write_params_file(path: Path, node_fqn: str, params: dict) -> Path:
    """Write ``{node_fqn: {ros__parameters: params}}`` (``node_fqn`` like ``/uav1/uav_controller``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({node_fqn: {'ros__parameters': params}}, sort_keys=False))
    return path
