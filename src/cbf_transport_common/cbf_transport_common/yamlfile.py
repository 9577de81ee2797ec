"""Reading config YAML without its traps: the scalars of YAML 1.2, no duplicate keys, and a
clear error for a tab.

PyYAML follows YAML 1.1, which reads ``1e-3`` as the string ``'1e-3'`` (a float needs a dot
there) and ``yes``, ``no``, ``on``, ``off`` as booleans (``priority: off`` would be ``False``),
and keeps the last of two equal keys of a mapping without a word. :func:`load_text` reads
scalars as YAML 1.2 does (``1e-3`` is a number; only ``true`` and ``false`` are booleans; ``off``
is the string ``'off'``), refuses a key that appears twice in one mapping (naming both lines and
the dotted key), and names the line of a tab used for indentation.
"""

from __future__ import annotations

import re

import yaml

from .validation import ConfigError

_BOOL = 'tag:yaml.org,2002:bool'
_FLOAT = 'tag:yaml.org,2002:float'


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2's booleans and floats."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_BOOL, _FLOAT)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver(_BOOL, re.compile(r'^(?:true|True|TRUE|false|False|FALSE)$'), list('tTfF'))
_Loader.add_implicit_resolver(_FLOAT, re.compile(
    r'''^(?:[-+]?(?:\.[0-9]+|[0-9][0-9_]*(?:\.[0-9_]*)?)(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$''', re.X), list('-+0123456789.'))


def load_text(text: str, where: str):
    """The data of the YAML document ``text`` of the file ``where`` (errors name it)."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _refuse_duplicates(node, where, '')
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise _syntax_error(exc, text, where) from None
    finally:
        loader.dispose()


def load_value(raw: str):
    """One value written on a command line (``--set key=1e-3``), read as in a file."""
    return load_text(raw, '<value>')


def _refuse_duplicates(node, where: str, path: str) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            if key is not None and key != '<<':
                dotted = f'{path}.{key}' if path else key
                line = key_node.start_mark.line + 1
                if key in seen:
                    raise ConfigError(
                        f'{where}: {dotted}: appears twice in the same mapping (lines {seen[key]} '
                        f'and {line}); YAML would keep only the last one without a word: remove '
                        'one of them')
                seen[key] = line
            _refuse_duplicates(value_node, where, f'{path}.{key}' if path else str(key))
    elif isinstance(node, yaml.SequenceNode):
        for k, item in enumerate(node.value):
            _refuse_duplicates(item, where, f'{path}[{k}]')


def _syntax_error(exc: yaml.YAMLError, text: str, where: str) -> ConfigError:
    for number, line in enumerate(text.splitlines(), 1):
        body = line.lstrip(' \t')
        indent = line[:len(line) - len(body)]
        if '\t' in indent and body and not body.startswith('#'):
            return ConfigError(f'{where}: line {number} is indented with a tab; YAML allows only '
                               'spaces for indentation: replace the tab with spaces')
    mark = getattr(exc, 'problem_mark', None)
    at = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
    problem = getattr(exc, 'problem', None) or str(exc)
    return ConfigError(f'{where}: not valid YAML{at}: {problem}; fix the syntax '
                       '(indentation, a missing colon or quote)')
