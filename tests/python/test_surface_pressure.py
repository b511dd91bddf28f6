"""Tests of examples/python/surface_pressure.py (the cylinder's Cp from a run's VTK frames).

Run with `python -m pytest tests/python/test_surface_pressure.py`; the karman binary is
$KARMAN_BIN, else target/release/karman. One run of the small scene started in the free stream,
0.3 time units with a frame every 0.1 (about 3 s).
"""

import csv
import subprocess
import sys
from pathlib import Path

import pytest
from karman_bin import karman_or_skip

ROOT = Path(__file__).resolve().parents[2]
KARMAN = karman_or_skip()
SCRIPT = ROOT / "examples" / "python" / "surface_pressure.py"
SMALL = str(ROOT / "fmu" / "resources" / "small.toml")
TIMEOUT = 300


def script(*args):
    proc = subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True,
                          text=True, timeout=TIMEOUT)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("surface") / "run"
    subprocess.run([KARMAN, "run", SMALL, "--quiet", "--threads", "1", "--t-end", "0.3",
                    "--out", str(out), "--set", 'initial.velocity="inflow"',
                    "--set", "inflow.ramp_time=0.0", "--set", "output.vtk_interval=0.1"],
                   check=True, timeout=TIMEOUT)
    return out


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
