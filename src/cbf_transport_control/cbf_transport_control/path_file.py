"""A payload path from a CSV file: rows ``t, x, y, z[, yaw]`` [s, m, m, m, rad; world].

* An optional first row of column names (``t, x, y, z`` or ``t, x, y, z, yaw``, any case);
  blank lines and lines starting with ``#`` are skipped; every row has the same 4 or 5 columns.
* At least 2 rows; the times strictly increasing, the first >= 0; every value a finite number.
* Without a yaw column the yaw is the constant ``default_yaw``.
* The path is the minimum-snap fit through every row (``polynomial_paths.min_snap``): it passes
  through each row at its time, is at rest at the first and last row (held before and after),
  and is continuous in position, velocity, acceleration, jerk, yaw, yaw rate and yaw
  acceleration. The times are plant times.

Every problem raises ConfigError naming the file, the line number (the ROW, counted from 1 as an
editor shows it) and the fix.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from cbf_transport_common.validation import ConfigError

from .polynomial_paths import PolynomialPath

COLUMNS = ('t', 'x', 'y', 'z', 'yaw')


def read_path_rows(path: str | Path) -> tuple[np.ndarray, list[int], bool]:
    """Parse and check the file. Returns ``(data, rows, has_yaw)``: ``data`` (K, 4 or 5) floats,
    ``rows`` the line number of each data row."""
    path = Path(path)
    name = str(path)
    if not path.is_file():
        raise ConfigError(f'{name}: no such path file; give the CSV of t, x, y, z[, yaw] rows '
                          '(a relative name is taken from the config file\'s folder)')
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ConfigError(f'{name}: not a text file; a path file is a CSV of t, x, y, z[, yaw] rows') from None
    data, rows = [], []
    ncol = None
    for lineno, fields in _lines(text):
        if not data and ncol is None and not _numeric(fields[0]):
            names = tuple(f.strip().lower() for f in fields)
            if names not in (COLUMNS[:4], COLUMNS):
                raise ConfigError(f'{name}: row {lineno}: header {", ".join(fields)!r} is not '
                                  't, x, y, z or t, x, y, z, yaw; name the columns so (or drop the header)')
            ncol = len(names)
            continue
        if ncol is None:
            ncol = len(fields)
            if ncol not in (4, 5):
                raise ConfigError(f'{name}: row {lineno}: {ncol} columns; a row is t, x, y, z '
                                  '(4 columns) or t, x, y, z, yaw (5 columns)')
        if len(fields) != ncol:
            raise ConfigError(f'{name}: row {lineno}: {len(fields)} columns, the file has {ncol} '
                              f'({", ".join(COLUMNS[:ncol])}); give every row the same columns')
        vals = []
        for col, raw in zip(COLUMNS, fields):
            try:
                v = float(raw)
            except ValueError:
                raise ConfigError(f'{name}: row {lineno}: {col} = {raw.strip()!r} is not a number; '
                                  'fix the value or remove the row') from None
            if not math.isfinite(v):
                raise ConfigError(f'{name}: row {lineno}: {col} = {raw.strip()!r} is not a finite '
                                  'number; fix the value or remove the row')
            vals.append(v)
        if data and not vals[0] > data[-1][0]:
            raise ConfigError(f'{name}: row {lineno}: t = {vals[0]:g} s is not after t = '
                              f'{data[-1][0]:g} s of row {rows[-1]}; the times must increase '
                              'strictly: sort the rows by t and remove duplicate times')
        if not data and vals[0] < 0.0:
            raise ConfigError(f'{name}: row {lineno}: t = {vals[0]:g} s is before the run starts; '
                              'the first time must be >= 0 s (plant time)')
        data.append(vals)
        rows.append(lineno)
    if len(data) < 2:
        raise ConfigError(f'{name}: {len(data)} data row(s)' + (f' (row {rows[0]})' if rows else '') +
                          '; a path needs at least 2 rows of t, x, y, z[, yaw] (a start and an end)')
    return np.array(data, dtype=float), rows, ncol == 5


def _numeric(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _lines(text: str):
    """(line number, fields) of every non-blank, non-comment line."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith('#'):
            continue
        yield lineno, next(csv.reader([s]))


def path_from_rows(data: np.ndarray, rows: list[int], has_yaw: bool, default_yaw: float = 0.0,
                   source: str = '') -> PolynomialPath:
    """The minimum-snap path through checked rows (:func:`read_path_rows`); its ``rows`` are the
    line numbers, so ``where(t)`` names the rows around a time, and ``source`` the file."""
    yaws = data[:, 4] if has_yaw else np.full(len(data), float(default_yaw))
    p = PolynomialPath.through(data[:, 0], data[:, 1:4], yaws, rows)
    p.source = source
    return p


def path_from_file(path: str | Path, default_yaw: float = 0.0) -> PolynomialPath:
    """The minimum-snap path through the rows of the file (module docstring)."""
    data, rows, has_yaw = read_path_rows(path)
    return path_from_rows(data, rows, has_yaw, default_yaw, str(path))
