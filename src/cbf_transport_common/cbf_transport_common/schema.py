"""Declarative config schemas: each config section is a frozen dataclass whose fields carry
their checks, and one generic reader (:func:`read`) reads any of them.

    @dataclass(frozen=True)
    class CableGains(Schema):
        k_q: float = spec(30.0, lo=0.0, lo_open=True, what='cable direction gain in 1/s^2')

``CableGains.from_section(sec)`` (that is ``read(CableGains, sec)``) reads every field with the
:class:`~cbf_transport_common.validation.Section` getter of its annotation:

============================ =========================================================
annotation                   read as
============================ =========================================================
``float`` / ``int`` / ``bool`` ``sec.float`` (``lo``, ``hi``, ``lo_open``, ``hi_open``) / ``sec.int`` / ``sec.bool``
``str``                      ``sec.str`` (``choices``), or ``sec.file`` with ``file=True``
``np.ndarray``               ``sec.array`` (``shape``, ``lo``, ``hi``; ``per='field'``: one
                             entry per row of that field, a single number repeated)
``tuple``                    with ``shape``: numbers (``sec.array``); else ``sec.strings``
a dataclass (:func:`section`) the sub-section ``key`` read by :func:`read` in turn
                             (``inline=True``: its keys sit in this section)
============================ =========================================================

so every value is checked with an error naming the file, the key, the value and the fix, and
is recorded in ``sec.trace`` (from which ``ros.declare_config`` declares the ROS parameters and
``paramfile`` writes the parameter files: the YAML check and the ROS descriptors are one
schema). Then the reader refuses unknown keys (``sec.finish``), builds the object and runs its
``check(self, sec)`` hook, the cross-field rules, each raising ``sec.error(key, ...)``.

Other field options: ``key`` (the YAML key, when it is not the field name), ``when`` (read the
field only when earlier fields have given values, ``{'yaw_mode': 'fixed'}``, or when a function
of the values read so far is true; otherwise it keeps its default and the key is unknown),
``presets`` (a ``str`` field whose value selects default overrides of the other fields,
``{value: {(sub_field, field): default}}``), ``convert`` (a function of the value read;
a ``ValueError`` it raises becomes the key's error).
"""

from __future__ import annotations

import contextvars
import dataclasses
import typing
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from .validation import Section


class _Required:
    def __repr__(self) -> str:
        return 'REQUIRED'


REQUIRED = _Required()      # a spec default: the key must be given
_READING = contextvars.ContextVar('cbf_schema_reading', default=False)


@dataclass(frozen=True)
class Spec:
    """The checks and YAML form of one field (see the module docstring)."""

    default: Any = REQUIRED     # YAML form of the default (REQUIRED: the key must be given)
    key: str | None = None
    what: str = ''
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple | None = None
    shape: tuple | None = None
    per: str | None = None
    file: bool = False
    when: Any = None
    presets: Mapping | None = None
    convert: Callable | None = None
    nested: type | None = None
    inline: bool = False
    nested_defaults: Mapping | None = None


def spec(default: Any = REQUIRED, *, factory: Callable | None = None, **options) -> Any:
    """A dataclass field with its :class:`Spec`. ``default`` is in YAML form (a list for an
    array); the object's default is built from it (``convert`` applied), or by ``factory``."""
    s = Spec(default=default, **options)
    if factory is None and isinstance(default, (list, np.ndarray)):
        def factory(d=default, c=s.convert):
            arr = np.array(d, dtype=float)
            return c(arr) if c else arr
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata={'spec': s})
    if default is REQUIRED:
        return dataclasses.field(metadata={'spec': s})
    return dataclasses.field(default=default, metadata={'spec': s})


def section(cls: type, *, key: str | None = None, inline: bool = False, when: Any = None,
            **defaults) -> Any:
    """A field holding the dataclass ``cls`` read from the sub-section ``key`` (default: the
    field name), or from this section's own keys with ``inline=True``. ``defaults``: the
    defaults of its fields in this place (e.g. which package a node comes from)."""
    s = Spec(key=key, when=when, nested=cls, inline=inline, nested_defaults=dict(defaults))
    return dataclasses.field(default_factory=lambda: cls(**defaults), metadata={'spec': s})


class Schema:
    """Mixin of a config-section dataclass: ``from_section`` reads it with :func:`read`."""

    @classmethod
    def from_section(cls, sec: Section, **defaults):
        return read(cls, sec, **defaults)


def read(cls: type, sec: Section, **defaults) -> Any:
    """Read the dataclass ``cls`` from ``sec`` (see the module docstring). ``defaults`` replace
    the declared defaults: ``name=value`` for a field, ``name={...}`` for a sub-section."""
    values = _read_fields(cls, sec, defaults)
    sec.finish()
    return _build(cls, values, sec)


def validate(obj: Any) -> None:
    """The schema's checks on an object built in code (call it from ``__post_init__``): the
    same ranges, choices and ``check`` rules as a file gets; errors read
    ``in code: ClassName.field: ...``. Does nothing while :func:`read` builds the object (the
    values were checked against the file). For flat schemas (no sub-sections)."""
    if _READING.get():
        return
    cls = type(obj)
    data = {s.key or f.name: _yaml_form(getattr(obj, f.name)) for f, s, _ in _fields(cls)}
    sec = Section(data, 'in code', cls.__name__)
    _read_fields(cls, sec, {})
    check = getattr(obj, 'check', None)
    if callable(check):
        check(sec)


def _build(cls: type, values: dict, sec: Section) -> Any:
    token = _READING.set(True)
    try:
        obj = cls(**values)
    finally:
        _READING.reset(token)
    check = getattr(obj, 'check', None)
    if callable(check):
        check(sec)
    return obj


def _read_fields(cls: type, sec: Section, defaults: Mapping) -> dict:
    values: dict = {}
    defaults = dict(defaults)
    pending = list(_fields(cls))
    while pending:
        later = [(f, s, t) for f, s, t in pending if s.per and s.per not in values]
        if len(later) == len(pending):
            raise TypeError(f'{cls.__name__}: fields {[f.name for f, _, _ in later]} depend on '
                            'fields that are not read before them')
        waiting = {f.name for f, _, _ in later}
        for f, s, t in pending:
            if f.name in waiting:
                continue
            if not _applies(s.when, values):
                continue
            values[f.name] = _read_one(sec, f, s, t, defaults, values)
            if s.presets is not None:
                defaults = _merge(_nest(s.presets[values[f.name]]), defaults)
        pending = later
    return values


def _read_one(sec: Section, f, s: Spec, t, defaults: Mapping, values: dict) -> Any:
    key = s.key or f.name
    if s.nested is not None:
        over = _merge(dict(s.nested_defaults or {}), defaults.get(f.name, {}))
        if s.inline:
            vals = _read_fields(s.nested, sec, over)
            return _build(s.nested, vals, sec)
        return read(s.nested, sec.sub(key), **over)
    default = defaults.get(f.name, s.default)
    if default is REQUIRED:
        default = None               # the Section getters' "required"
    rng = {k: v for k, v in (('lo', s.lo), ('hi', s.hi)) if v is not None}
    what = s.what
    if t is float:
        val = sec.float(key, default, lo_open=s.lo_open, hi_open=s.hi_open, what=what, **rng)
    elif t is int:
        val = sec.int(key, default, what=what, **rng)
    elif t is bool:
        val = sec.bool(key, default, what=what)
    elif t is str and s.file:
        val = sec.file(key, default, what=what)
    elif t is str:
        val = sec.str(key, default, choices=s.choices, what=what)
    elif t is np.ndarray or (t is tuple and s.shape is not None):
        shape, broadcast = s.shape, None
        if s.per is not None:
            n = len(values[s.per])
            shape, broadcast = (n,), n
            if isinstance(default, (int, float)) and not isinstance(default, bool):
                default = [float(default)] * n
        arr = sec.array(key, default, shape=shape, lo_open=s.lo_open, what=what,
                        broadcast=broadcast, **rng)
        val = tuple(arr.tolist()) if t is tuple else arr
    elif t is tuple:
        val = sec.strings(key, default, what=what)
    else:
        raise TypeError(f'schema: field {f.name} has an annotation the reader does not know: {t!r}')
    if s.convert is not None:
        try:
            val = s.convert(val)
        except ValueError as exc:
            raise sec.error(key, str(exc)) from None
    return val


def _applies(when, values: dict) -> bool:
    if when is None:
        return True
    if callable(when):
        return bool(when(values))
    for name, want in when.items():
        alts = want if isinstance(want, tuple) else (want,)
        if values.get(name) not in alts:
            return False
    return True


_FIELDS: dict = {}


def _fields(cls: type) -> list:
    """``(field, Spec, resolved annotation)`` of every field of ``cls`` that has a Spec."""
    if cls not in _FIELDS:
        hints = typing.get_type_hints(cls)
        out = []
        for f in dataclasses.fields(cls):
            s = f.metadata.get('spec')
            if s is not None:
                out.append((f, s, hints[f.name]))
        _FIELDS[cls] = out
    return _FIELDS[cls]


def keys_of(cls: type) -> dict:
    """``{field name: YAML key}`` of ``cls`` (e.g. for a ``to_dict`` in the section's layout)."""
    return {f.name: s.key or f.name for f, s, _ in _fields(cls)}


def _nest(flat: Mapping) -> dict:
    """``{('cbf', 'bound'): 'paper'}`` -> ``{'cbf': {'bound': 'paper'}}``."""
    out: dict = {}
    for path, value in flat.items():
        path = (path,) if isinstance(path, str) else tuple(path)
        d = out
        for part in path[:-1]:
            d = d.setdefault(part, {})
        d[path[-1]] = value
    return out


def _merge(under: Mapping, over: Mapping) -> dict:
    out = dict(under)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out


def _yaml_form(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value

