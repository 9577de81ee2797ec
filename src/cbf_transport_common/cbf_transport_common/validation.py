"""One mechanism for checking configuration: every section of a config file is read through
these getters (by the generic reader of ``schema.py``), so every error names the file, the
key, the value and the fix.

A :class:`ConfigError` message reads like::

    config/paper.yaml: system.payload_mass: must be > 0, got -1.8 (the payload's mass in kg)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np


class ConfigError(ValueError):
    """A configuration value is missing, malformed or out of range."""


class Section:
    """Typed, range-checked reads from one mapping of a config file.

    ``Section(data, where='config/paper.yaml', path='system')``; every getter records which
    keys were read so :meth:`finish` can reject unknown (misspelt) keys.
    """

    def __init__(self, data: Any, where: str = '<config>', path: str = '',
                 trace: list | None = None):
        self.trace: list[Param] = [] if trace is None else trace
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ConfigError(f'{where}: {path or "<top>"}: must be a mapping of keys to values, '
                              f'got {type(data).__name__} {data!r:.60}')
        self.data = data
        self.where = where
        self.path = path
        self._read: set[str] = set()

    def key(self, name: str) -> str:
        return f'{self.path}.{name}' if self.path else name

    def error(self, name: str, msg: str) -> ConfigError:
        return ConfigError(f'{self.where}: {self.key(name)}: {msg}')

    def has(self, name: str) -> bool:
        return name in self.data

    def _get(self, name: str, default: Any) -> Any:
        self._read.add(name)
        if name not in self.data:
            if default is _REQUIRED:
                raise self.error(name, 'is missing; add it to the file')
            return default
        raw = self.data[name]
        if raw is None:
            if isinstance(default, Mapping):
                raise self.error(name, 'is empty (~, null or nothing after the colon); give its '
                                       'keys, or remove the line to take the defaults')
            take = '' if default is _REQUIRED else f' ({_show(default)})'
            raise self.error(name, 'is empty (~, null or nothing after the colon); give it a '
                                   f'value, or remove the line to take the default{take}')
        return raw

    def sub(self, name: str, required: bool = False) -> 'Section':
        raw = self._get(name, _REQUIRED if required else {})
        return Section(raw, self.where, self.key(name), self.trace)

    def float(self, name: str, default: Any = None, *, lo: float | None = None,
              hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
              what: str = '') -> float:
        raw = self._get(name, _REQUIRED if default is None else default)
        val = self._check_float(name, raw, lo, hi, lo_open, hi_open, what)
        self._record(name, 'float', val, lo, hi, what)
        return val

    def _check_float(self, name, raw, lo, hi, lo_open, hi_open, what) -> float:
        hint = f' ({what})' if what else ''
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise self.error(name, f'must be a number, got {type(raw).__name__} {raw!r:.40}{hint}'
                                   f'{_number_text_hint(raw)}')
        val = float(raw)
        if not math.isfinite(val):
            raise self.error(name, f'must be finite, got {val}{hint}')
        if lo is not None and (val < lo or (lo_open and val == lo)):
            raise self.error(name, f'must be {">" if lo_open else ">="} {lo}, got {val}{hint}')
        if hi is not None and (val > hi or (hi_open and val == hi)):
            raise self.error(name, f'must be {"<" if hi_open else "<="} {hi}, got {val}{hint}')
        return val

    def int(self, name: str, default: Any = None, *, lo: int | None = None,
            hi: int | None = None, what: str = '') -> int:
        raw = self._get(name, _REQUIRED if default is None else default)
        hint = f' ({what})' if what else ''
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise self.error(name, f'must be an integer, got {type(raw).__name__} {raw!r:.40}{hint}'
                                   f'{_number_text_hint(raw)}')
        if lo is not None and raw < lo:
            raise self.error(name, f'must be >= {lo}, got {raw}{hint}')
        if hi is not None and raw > hi:
            raise self.error(name, f'must be <= {hi}, got {raw}{hint}')
        self._record(name, 'int', raw, lo, hi, what)
        return raw

    def bool(self, name: str, default: Any = None, what: str = '') -> bool:
        raw = self._get(name, _REQUIRED if default is None else default)
        if not isinstance(raw, bool):
            fix = ('; write true or false (YAML 1.2, which these files follow, reads yes, no, on '
                   'and off as text)' if isinstance(raw, str) and raw.lower() in _YES_NO else '')
            raise self.error(name, f'must be true or false, got {raw!r:.40}' + (f' ({what})' if what else '')
                             + fix)
        self._record(name, 'bool', raw, None, None, what)
        return raw

    def str(self, name: str, default: Any = None, *, choices: Iterable[str] | None = None,
            what: str = '') -> str:
        raw = self._get(name, _REQUIRED if default is None else default)
        if not isinstance(raw, str):
            one_of = f' (one of {", ".join(sorted(choices))})' if choices else ''
            fix = ("; quote a word that YAML reads as a boolean, e.g. 'off'" if isinstance(raw, bool)
                   else '')
            raise self.error(name, f'must be a string{one_of}, got {raw!r:.40}'
                             + (f' ({what})' if what else '') + fix)
        if choices is not None and raw not in choices:
            raise self.error(name, f'must be one of {", ".join(sorted(choices))}; got {raw!r}')
        self._record(name, 'str', raw, None, None, what, choices=tuple(choices or ()))
        return raw

    def file(self, name: str, default: Any = None, *, what: str = '') -> str:
        """A file name. A relative one is taken from the folder of the config file (``where``,
        when it names a file), else from the current directory; the absolute name is returned
        and recorded, so a node given it as a parameter reads the same file from any working
        directory. An empty string stays empty (the caller says what is missing)."""
        raw = self._get(name, _REQUIRED if default is None else default)
        if not isinstance(raw, str):
            raise self.error(name, f'must be a file name (a string), got {raw!r:.40}' + (f' ({what})' if what else ''))
        val = ''
        if raw:
            p = Path(raw).expanduser()
            if not p.is_absolute():
                p = (Path(self.where).parent if Path(self.where).is_file() else Path.cwd()) / p
            val = str(p.resolve())
        self._record(name, 'str', val, None, None, what)
        return val

    def strings(self, name: str, default: Any = None, *, what: str = '') -> tuple:
        """A list of strings (e.g. a command line), returned as a tuple."""
        raw = self._get(name, _REQUIRED if default is None else default)
        if not isinstance(raw, (list, tuple)) or not all(isinstance(x, str) for x in raw):
            raise self.error(name, f'must be a list of strings, got {raw!r:.60}'
                             + (f' ({what})' if what else ''))
        val = tuple(raw)
        self._record(name, 'strings', val, None, None, what)
        return val

    def array(self, name: str, default: Any = None, *, shape: tuple | None = None,
              lo: float | None = None, hi: float | None = None, lo_open: bool = False,
              what: str = '', broadcast: int | None = None) -> np.ndarray:
        """A list (or list of lists) of numbers; ``shape`` may hold ``None`` for any length.

        ``broadcast=n``: a single number is accepted too and repeated ``n`` times (e.g. one
        mass for every UAV); a list must then have exactly ``n`` entries.
        """
        raw = self._get(name, _REQUIRED if default is None else default)
        hint = f' ({what})' if what else ''
        if broadcast is not None and isinstance(raw, (int, float)) and not isinstance(raw, bool):
            raw = [raw] * broadcast
        if broadcast is not None and isinstance(raw, (list, tuple)) and len(raw) != broadcast:
            raise self.error(name, f'must have one entry per UAV ({broadcast}), got {len(raw)}{hint}')
        try:
            arr = np.array(raw, dtype=float)
        except (TypeError, ValueError):
            raise self.error(name, f'must be a list of numbers, got {raw!r:.60}{hint}') from None
        if arr.dtype == object or isinstance(raw, (str, bool)) or (
                np.ndim(raw) > 0 and _has_bool(raw)):
            raise self.error(name, f'must be a list of numbers, got {raw!r:.60}{hint}')
        if shape is not None:
            ok = arr.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, arr.shape))
            if not ok:
                want = ' x '.join('N' if s is None else str(s) for s in shape)
                if arr.ndim == 0:
                    example = (f', e.g. {_show(default)}' if isinstance(default, (list, tuple, np.ndarray))
                               and np.size(default) else '')
                    raise self.error(name, f'must have shape {want}: a list, got the single number '
                                           f'{raw!r:.40}{hint}; write it in brackets{example}')
                raise self.error(name, f'must have shape {want}, got shape '
                                       f'{" x ".join(map(str, arr.shape))}{hint}')
        if not np.all(np.isfinite(arr)):
            raise self.error(name, f'must hold finite numbers only, got {raw!r:.60}{hint}')
        if lo is not None and (np.any(arr < lo) or (lo_open and np.any(arr == lo))):
            raise self.error(name, f'every entry must be {">" if lo_open else ">="} {lo}, got {raw!r:.60}{hint}')
        if hi is not None and np.any(arr > hi):
            raise self.error(name, f'every entry must be <= {hi}, got {raw!r:.60}{hint}')
        self._record(name, 'array', arr, lo, hi, what, shape=arr.shape)
        return arr

    def _record(self, name, kind, value, lo, hi, what, choices=(), shape=()):
        self.trace.append(Param(self.key(name), kind, value, lo, hi, what, choices, tuple(shape)))

    def finish(self) -> None:
        """Reject keys that no getter read: they are misspelt or misplaced."""
        unknown = sorted(set(map(str, self.data)) - self._read)
        if unknown:
            known = ', '.join(sorted(self._read)) or '(none)'
            raise ConfigError(f'{self.where}: {self.path or "<top>"}: unknown key(s) '
                              f'{", ".join(unknown)}; known keys here: {known}')


@dataclass(frozen=True)
class Param:
    """One value read from a config section: its full key, kind, resolved value and limits.

    The list of these (``Section.trace``) is the schema of a config section as its reader
    actually applies it; the node wrappers declare their ROS parameters from it, so the YAML
    checks and the ROS parameter descriptors cannot drift apart.
    """

    key: str
    kind: str            # 'float' | 'int' | 'bool' | 'str' | 'array' | 'strings'
    value: Any
    lo: float | None
    hi: float | None
    what: str
    choices: tuple = ()
    shape: tuple = ()


_YES_NO = ('yes', 'no', 'on', 'off', 'y', 'n')


def _show(value: Any) -> str:
    """A default as it would be written in the file."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return repr(value) if isinstance(value, str) else str(value)


def _number_text_hint(raw: Any) -> str:
    """The fix for a number that arrived as text (YAML 1.1 reads ``1e-3`` as a string)."""
    if isinstance(raw, str):
        try:
            val = float(raw)
        except ValueError:
            return ''
        return (f'; {raw!r} is text here (YAML 1.1 reads a number with an exponent but no '
                f'decimal point as a string): write it as {val!r}')
    return ''


def _has_bool(raw: Any) -> bool:
    if isinstance(raw, bool):
        return True
    if isinstance(raw, (list, tuple)):
        return any(_has_bool(x) for x in raw)
    return False


_REQUIRED = object()
