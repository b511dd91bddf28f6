"""`karman analyse` on the command line: one run folder gives its figures as summary.json's
keys; several give each run's figures and their spread, and name the scene keys they differ
in (a round-off ensemble through `solver.sort_interval`); a missing folder is an error that
names it (a few seconds).

Run with `python -m pytest tests/python/test_analyse.py`; the karman binary is $KARMAN_BIN,
else target/release/karman.
"""

import json
import subprocess

from karman_bin import SMALL, TIMEOUT, karman_or_skip, karman_run

KARMAN = karman_or_skip()
FIGURES = ["strouhal_probe", "strouhal_lift", "cd_mean", "cl_amplitude",
           "cl_high_frequency_ratio"]


def analyse(*args):
    proc = subprocess.run([KARMAN, "analyse", *map(str, args)], capture_output=True, text=True,
                          timeout=TIMEOUT)
    return proc.returncode, proc.stdout, proc.stderr


def small_runs(tmp_path, intervals):
    return [karman_run(KARMAN, SMALL, tmp_path / f"sort{k}", 0.4, 'initial.velocity="inflow"',
                       "inflow.ramp_time=0.0", "output.vtk_interval=0.0", "analysis.start=0.2",
                       f"solver.sort_interval={k}") for k in intervals]


def test_one_folder_gives_its_summary_figures(tmp_path):
    [run] = small_runs(tmp_path, [25])
    status, out, err = analyse(run)
    assert status == 0, err
    figures = json.loads(out)
    summary = json.loads((run / "summary.json").read_text())
    for key in FIGURES:
        assert figures[key] == summary[key], key
    assert "runs" not in figures


def test_several_folders_give_each_run_and_the_spread(tmp_path):
    runs = small_runs(tmp_path, [3, 25])
    status, out, err = analyse(*runs, "--start", "0.25")
    assert status == 0, err
    ensemble = json.loads(out)
    assert [r["folder"] for r in ensemble["runs"]] == [str(r) for r in runs]
    assert all(r["analysis_start"] == 0.25 for r in ensemble["runs"])
    assert ensemble["scenes_differ_in"] == ["solver.sort_interval"]
    cd = ensemble["cd_mean"]
    values = [r["cd_mean"] for r in ensemble["runs"]]
    assert cd["runs"] == 2
    assert cd["min"] == min(values) and cd["max"] == max(values)
    assert cd["min"] <= cd["mean"] <= cd["max"]
    # Round-off alone over 40 steps: the two runs' mean drag agree to many digits.
    assert cd["std"] < 1e-9 * abs(cd["mean"])
    # No shedding period in 0.15 time units: no Strouhal number, and no spread of one.
    assert ensemble["strouhal_lift"] is None


def test_a_missing_folder_is_an_error_that_names_it(tmp_path):
    [run] = small_runs(tmp_path, [25])
    status, out, err = analyse(run, tmp_path / "nowhere")
    assert status != 0 and out == ""
    assert "nowhere" in err
