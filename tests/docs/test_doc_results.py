"""Every number the docs print in a result block is the number the code gives now (``cbf_docs``):
the README's headline table, the results matrix, the collision study, the paths, the live switch,
the fault, the lab profile, the two plants. A change to the controllers, the plant or a scenario
file that moves a printed digit fails here until the docs are rewritten (``cbf_docs --write``).

Then what the lab-profile table claims (config/paper_lab.yaml: motion capture at 120 Hz, 10 ms
late, 1 mm and 0.5 deg of noise, 1 % of the frames lost; a 30 ms motor lag; the estimator; the
measurement-robust margin), on the same in-process runs (``doc_results.run`` keeps them: here,
after the check, nothing is flown twice) -- the graph gives the same numbers
(tests/estimation/test_estimator_graph.py)."""

import numpy as np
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


LAB = 'paper_lab.yaml'
NOISY = {'sensors': {'position_noise': 0.003, 'attitude_noise': 0.026}}     # three times the lab's noise


def test_the_lab_profile_flies_the_paper_scenario_inside_the_cones():
    res, m, _ = doc_results.run(LAB)
    assert not m['lost'] and m['slack_steps'] == 0 and m['min_D'] > 0.0
    assert m['min_h'] >= 0.0, m['min_h']
    assert m['position_rms'] < 0.03, m['position_rms']
    e = m['estimation']                                   # the estimate against the truth, every step
    assert e['x_L']['rms'] < 0.002 and e['R_L_deg']['rms'] < 1.0 and e['q']['rms'] < 0.01, e
    assert 0.0 < e['omega']['rms'] < 0.1
    assert e['q_within_bound'] > 0.95 and e['omega_within_bound'] > 0.95
    # the controllers flew on the estimate, not on the truth
    assert not np.allclose(res.extra['estimate']['q'], res.q)


def test_without_the_cbf_the_same_estimates_leave_the_cones():
    _, m, _ = doc_results.run(LAB, controller={'cbf': {'enabled': False}})
    assert m['min_h'] < -0.05


def test_the_robust_margin_keeps_the_cone_where_the_papers_cbf_on_the_same_estimates_leaves_it():
    _, paper, _ = doc_results.run(LAB, **NOISY, controller={'cbf': {'robust': {'enabled': False}}})
    _, robust, _ = doc_results.run(LAB, **NOISY)
    assert paper['min_h'] < 0.0 <= robust['min_h'], (paper['min_h'], robust['min_h'])
    assert robust['slack_steps'] == 0 and robust['min_D'] > 0.0
