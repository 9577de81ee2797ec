"""Every number the docs print in a result block is the number the code gives now (``cbf_docs``):
the README's headline table, the results matrix, the collision study, the paths, the live switch,
the fault, the lab profile, the two plants. A change to the controllers, the plant or a scenario
file that moves a printed digit fails here until the docs are rewritten (``cbf_docs --write``)."""

import pytest

from cbf_transport_jobs import doc_results

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1800)]


def test_every_result_block_of_the_docs_is_what_the_code_gives(capsys):
    root = doc_results.root()
    found = {str(p.relative_to(root)): doc_results.blocks_in(p.read_text()) for p in doc_results.docs()}
    assert {'headline', 'matrix', 'fault', 'lab', 'live'} <= set(found['README.md']), found
    code = doc_results.main(['--check'])
    assert code == 0, capsys.readouterr().err[-6000:]


def test_a_changed_digit_is_caught(tmp_path, monkeypatch):
    """The check compares the doc's text: one digit off in a block is a difference."""
    readme = doc_results.root() / 'README.md'
    text = readme.read_text()
    block = doc_results.BLOCK.search(text)
    body = block.group(3)
    changed = body.replace('0', '9', 1) if '0' in body else body + 'x'
    doc = tmp_path / 'README.md'
    doc.write_text(text.replace(body, changed, 1))
    monkeypatch.setattr(doc_results, 'docs', lambda: [doc])
    monkeypatch.setitem(doc_results.RESULTS, block.group(2), lambda: body)
    for name in doc_results.blocks_in(doc.read_text()):
        if name != block.group(2):
            monkeypatch.setitem(doc_results.RESULTS, name, lambda name=name: _current(text, name))
    assert doc_results.main(['--check']) == 1


def _current(text: str, name: str) -> str:
    return next(m.group(3) for m in doc_results.BLOCK.finditer(text) if m.group(2) == name)
