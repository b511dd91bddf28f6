"""Tests of examples/python/pair_rows.py (pair-table rows by kind of particle from a VTK frame).

Run with `python -m pytest tests/python/test_pair_rows.py`; the karman binary is $KARMAN_BIN,
else target/release/karman. Two steps of `seed` with a frame after each (about 10 s).
"""

import re

import pytest
from karman_bin import ROOT, karman_or_skip, karman_run, run_script

KARMAN = karman_or_skip()
SCRIPT = ROOT / "examples" / "python" / "pair_rows.py"


def script(*args):
    return run_script(SCRIPT, *args)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return karman_run(KARMAN, "seed", tmp_path_factory.mktemp("rows") / "seed", 0.02,
                      "output.vtk_interval=0.01")


def test_pair_members_have_the_longest_rows(run):
    """In the buffer the members sit at the fine number density with h up to the coarse one's:
    their rows are about 1.5 times a free particle's; free fine and free coarse particles have
    the same rows (h scales with the spacing)."""
    status, text = script(run)
    assert status == 0, text
    rows = {m.group(1).strip(): (int(m.group(2)), float(m.group(3)), float(m.group(4)))
            for m in re.finditer(r"^\s*(free, level \d|pair members|walls and strips)\s+(\d+)\s+([\d.]+)\s+([\d.]+)$",
                                 text, re.M)}
    assert set(rows) == {"free, level 0", "free, level 1", "pair members", "walls and strips"}, text
    fine, coarse, members = rows["free, level 0"][1], rows["free, level 1"][1], rows["pair members"][1]
    assert abs(coarse / fine - 1) < 0.05, text
    assert 1.3 < members / fine < 1.7, text
    assert abs(sum(r[2] for r in rows.values()) - 1) < 0.01, text
    total = int(re.search(r"(\d+) particles, \d+ pairs", text).group(1))
    assert sum(r[0] for r in rows.values()) == total, text


def test_bad_input_is_refused_with_a_message(tmp_path):
    status, text = script(tmp_path / "missing")
    assert status == 2 and "no run folder" in text, text
