"""The house rules, checked: the code passes the lint (ruff, ``ruff.toml``), nothing in src/ is
dead code (vulture at 80 % confidence), and no source file is longer than 500 lines."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MAX_LINES = 500


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_ruff_finds_nothing():
    r = _run('ruff', 'check', 'src', 'tests')
    assert r.returncode == 0, r.stdout + r.stderr


def test_vulture_finds_no_dead_code_in_src():
    r = _run('vulture', 'src', '--min-confidence', '80', '--exclude', '*/build/*,*/install/*')
    assert r.returncode == 0 and not r.stdout.strip(), r.stdout + r.stderr


def test_no_source_file_is_longer_than_500_lines():
    long = {str(p.relative_to(ROOT)): n for p in sorted((ROOT / 'src').rglob('*.py'))
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f'split these by responsibility: {long}'
