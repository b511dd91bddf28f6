"""Tests of examples/python/surface_pressure.py (the cylinder's Cp from a run's VTK frames).

Run with `python -m pytest tests/python/test_surface_pressure.py`; the karman binary is
$KARMAN_BIN, else target/release/karman. One run of the small scene started in the free stream,
0.3 time units with a frame every 0.1 (about 3 s).
"""

import csv

import pytest
from karman_bin import ROOT, karman_or_skip, run_script, started_small_run

KARMAN = karman_or_skip()
SCRIPT = ROOT / "examples" / "python" / "surface_pressure.py"


def script(*args):
    return run_script(SCRIPT, *args)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return started_small_run(KARMAN, tmp_path_factory.mktemp("surface") / "run")


def test_started_cylinder_has_stagnation_pressure_in_front_and_suction_on_the_shoulders(run, tmp_path):
    """Just after an impulsive start the flow is close to potential flow, Cp = 1 − 4 sin²θ: the
    front near +1, the shoulders near −3 (raised here by the 5 D high box's blockage)."""
    csv_path = tmp_path / "cp.csv"
    status, text = script(run, "--from", "0.15", "--out", csv_path)
    assert status == 0, text
    with open(csv_path, newline="") as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames == ["theta_deg", "cp", "samples"]
        rows = list(reader)
    assert [float(r["theta_deg"]) for r in rows] == [10, 30, 50, 70, 90, 110, 130, 150, 170]
    cp = {float(r["theta_deg"]): float(r["cp"]) for r in rows}
    assert 0.5 < cp[10] < 2.5, cp
    assert -4.0 < cp[90] < -1.5, cp
    assert cp[90] < cp[170] and cp[90] < cp[10], cp
    assert all(int(r["samples"]) > 0 for r in rows)


def test_bad_input_is_refused_with_a_message(run, tmp_path):
    status, text = script(tmp_path / "missing")
    assert status == 2 and "no run folder" in text, text
    status, text = script(run, "--from", "50")
    assert status == 2 and "no VTK frame" in text, text
    status, text = script(run, "--bins", "0")
    assert status == 2 and "--bins" in text, text
