"""Tests of examples/python/wall_concentration.py (the particle concentration next to the body).

Run with `python -m pytest tests/python/test_wall_concentration.py`; the karman binary is
$KARMAN_BIN, else target/release/karman. The small scene started in the free stream, 0.3 time
units with a frame every 0.1 (about 3 s).
"""

import re

import pytest
from karman_bin import ROOT, karman_or_skip, run_script, started_small_run

KARMAN = karman_or_skip()
SCRIPT = ROOT / "examples" / "python" / "wall_concentration.py"
ROW = re.compile(r"^(\d)-\d d\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+(-?[\d.]+)\s+(-?[\d.]+)\s+(-?[\d.]+)",
                 re.M)


def script(*args):
    return run_script(SCRIPT, *args)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return started_small_run(KARMAN, tmp_path_factory.mktemp("concentration") / "run")


def test_concentration_is_one_and_the_wall_rings_stand_for_the_solid(run):
    """C ≈ 1 in every band; the wall holds a fifth or so of the first band's C and none beyond
    the kernel's reach; its share of ∇C points into the body, balanced by the fluid's, and is
    within 5 % of the solid annulus' integral."""
    status, text = script(run, "--from", "0.1")
    assert status == 0, text
    rows = [tuple(float(v) for v in m.groups()) for m in ROW.finditer(text)]
    assert [int(r[0]) for r in rows] == [0, 1, 2, 3], text
    for band, n, s, c, c_wall, g_wall, g_fluid, total in rows:
        assert n > 10 and band < s < band + 1, text
        assert 0.95 < c < 1.05, text
        assert abs(total) < 0.05, text
    first = rows[0]
    assert 0.1 < first[4] < 0.3 and first[5] < -0.2 and first[6] > 0.2, text
    assert rows[3][4] == 0.0, text
    rings, solid = map(float, re.search(r"the rings (-?[\d.]+), the solid annulus they stand for (-?[\d.]+)",
                                        text).groups())
    assert abs(rings / solid - 1) < 0.05, text


def test_bad_input_is_refused_with_a_message(run, tmp_path):
    status, text = script(tmp_path / "missing")
    assert status == 2 and "no run folder" in text, text
    status, text = script(run, "--from", "50")
    assert status == 2 and "no VTK frame" in text, text
    status, text = script(run, "--bands", "0")
    assert status == 2 and "--bands" in text, text
