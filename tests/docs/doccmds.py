"""The commands the docs show, read the way a reader sees them (no ROS).

A doc's commands are

* every line of a fenced block marked ``bash`` or ``sh`` (``\\`` continues a line; ``#`` lines are
  comments), one block at a time, as a user pastes it into a shell: :class:`Block`;
* ``console`` blocks: transcripts, ``$ COMMAND`` followed by what it prints (``...`` stands for
  any text): the command runs and its output must contain the shown lines (numbers and all); a
  transcript that shows an error (a shown line says ``error``) is one of a command that fails,
  so there a non-zero exit is what the doc shows, not a failure (:attr:`Block.shows_error`);
* a ``text`` block right after a ``bash`` block: what that block prints (checked the same way);
* every inline code span that starts with ``ros2_ws/cbf`` and is not a synopsis (a synopsis has
  placeholders: ``[...]``, ``|``, ``...`` or a word in capitals such as ``BAG``, ``DIR``, ``FILE``).

A line ending in ``# not run as shown: <why>`` is one a reader should not paste as it is; the doc
test skips it and the reason is there for the reader to see.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

SKIP_MARK = '# not run as shown:'
_PLACEHOLDER = re.compile(r'\b[A-Z][A-Z0-9_]{1,}\b(?![=.])|\[|\]|\.\.\.|\|')
_ENV_ASSIGN = re.compile(r'^[A-Z_][A-Z0-9_]*=')


@dataclass
class Block:
    doc: Path
    line: int                      # 1-based line of the block's first command in the doc
    commands: list[str]            # logical lines (continuations joined)
    expected: list[str] = field(default_factory=list)   # lines its output must contain, in order
    skipped: list[str] = field(default_factory=list)    # lines marked SKIP_MARK (with their reason)
    kind: str = 'bash'             # bash, console or inline

    @property
    def shows_error(self) -> bool:
        return self.kind == 'console' and any('error' in ln.lower() for ln in self.expected)

    @property
    def where(self) -> str:
        return f'{self.doc.name}:{self.line}'


def _logical(lines: list[str]) -> list[str]:
    out, cur = [], ''
    for raw in lines:
        s = raw.rstrip()
        if not cur and (not s.strip() or s.strip().startswith('#')):
            continue
        if s.endswith('\\'):
            cur += s[:-1].rstrip() + ' '
            continue
        out.append((cur + s.strip()).strip())
        cur = ''
    if cur:
        out.append(cur.strip())
    return out


def is_synopsis(span: str) -> bool:
    """Whether an inline span names placeholders instead of values (not meant to run as shown)."""
    body = ' '.join(w for w in span.split() if not _ENV_ASSIGN.match(w))
    return bool(_PLACEHOLDER.search(body))


def blocks(doc: Path) -> list[Block]:
    """The commands of ``doc`` in reading order (see the module docstring)."""
    text = doc.read_text()
    lines = text.split('\n')
    out: list[Block] = []
    k = 0
    fence = re.compile(r'^(\s*)```(\w*)\s*$')
    while k < len(lines):
        m = fence.match(lines[k])
        if not m:
            for span in re.findall(r'`(ros2_ws/cbf[^`]*)`', lines[k]):
                if not is_synopsis(span):
                    out.append(Block(doc, k + 1, [span.strip()], kind='inline'))
            k += 1
            continue
        lang, start = m.group(2), k + 1
        end = start
        while end < len(lines) and not lines[end].strip().startswith('```'):
            end += 1
        body = lines[start:end]
        k = end + 1
        if lang in ('bash', 'sh'):
            cmds = _logical(body)
            run = [c for c in cmds if SKIP_MARK not in c]
            out.append(Block(doc, start + 1, run, skipped=[c for c in cmds if SKIP_MARK in c]))
        elif lang == 'console':
            cmd, exp = None, []
            for raw in body:
                if raw.startswith('$ '):
                    if cmd:
                        out.append(Block(doc, start + 1, [cmd], expected=exp, kind='console'))
                    cmd, exp = raw[2:].strip(), []
                elif raw.strip():
                    exp.append(raw.strip())
            if cmd:
                out.append(Block(doc, start + 1, [cmd], expected=exp, kind='console'))
        elif lang == 'text' and out and out[-1].kind == 'bash' and out[-1].line < start:
            out[-1].expected += [ln.strip() for ln in body if ln.strip()]
    return out


def output_matches(expected: list[str], output: str) -> str | None:
    """None when every expected line occurs in ``output``, in order (whitespace runs are one
    space; ``...`` in an expected line matches any text); else the first line that does not."""
    norm = [' '.join(ln.split()) for ln in output.splitlines()]
    pos = 0
    for exp in expected:
        pat = re.compile('.*'.join(re.escape(part) for part in ' '.join(exp.split()).split('...')))
        while pos < len(norm) and not pat.search(norm[pos]):
            pos += 1
        if pos == len(norm):
            # a wrapped line in the doc: try the output joined
            if pat.search(' '.join(norm)):
                continue
            return exp
        pos += 1
    return None
