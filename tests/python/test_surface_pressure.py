"""Tests of examples/python/surface_pressure.py (the cylinder's Cp from a run's VTK frames).

Run with `python -m pytest tests/python/test_surface_pressure.py`; the karman binary is
$KARMAN_BIN, else target/release/karman. Runs of the small scene started in the free stream,
0.3 time units with a frame every 0.1, the second also with its mean fields (about 3 s each).
"""

import csv

import pytest
from karman_bin import ROOT, SMALL, karman_or_skip, karman_run, run_script, started_small_run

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


@pytest.fixture(scope="module")
def mean_run(tmp_path_factory):
    return karman_run(KARMAN, SMALL, tmp_path_factory.mktemp("surface_mean") / "run", 0.3,
                      'initial.velocity="inflow"', "inflow.ramp_time=0.0", "output.vtk_interval=0.1",
                      "output.mean_fields=0.25", "analysis.start=0.15")


def test_the_mean_surface_of_every_step_is_read_first(mean_run, tmp_path):
    """The run's mean_surface.csv lists each ring particle with its mean p and Cp; the script
    reads it before the frames and gives the same picture of the flow as the frames (front
    near +1, suction on the shoulders), within the frames' sampling error."""
    lines = (mean_run / "mean_surface.csv").read_text().splitlines()
    assert lines[0].startswith("# mean over ") and "p_ref = " in lines[0], lines[0]
    assert lines[1] == "theta_deg,p,cp", lines[1]
    theta = sorted(float(l.split(",")[0]) for l in lines[2:])
    gaps = [b - a for a, b in zip(theta, theta[1:])] + [theta[0] + 360 - theta[-1]]
    assert len(theta) > 20 and -180 < theta[0] and theta[-1] <= 180, theta
    assert max(gaps) < 1.1 * 360 / len(theta), theta
    out = tmp_path / "cp.csv"
    status, text = script(mean_run, "--out", out)
    assert status == 0 and "mean_surface.csv, mean over" in text, text
    with open(out, newline="") as f:
        mean = {float(r["theta_deg"]): float(r["cp"]) for r in csv.DictReader(f)}
    assert 0.5 < mean[10] < 2.5 and -4.0 < mean[90] < -1.5 and mean[90] < mean[170], mean
    status, text = script(mean_run, "--frames", "--from", "0.15", "--out", out)
    assert status == 0 and "frames, t = 0.2 to 0.3" in text, text
    with open(out, newline="") as f:
        frames = {float(r["theta_deg"]): float(r["cp"]) for r in csv.DictReader(f)}
    assert all(abs(mean[t] - frames[t]) < 0.5 for t in mean), (mean, frames)
    status, text = script(mean_run, "--from", "0.15")
    assert status == 2 and "--frames" in text, text
