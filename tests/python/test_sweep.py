"""Tests of the Dask sweep driver examples/python/sweep.py against the karman CLI.

Run with `python -m pytest tests/python/test_sweep.py` (needs `dask[distributed]`); the karman
binary is $KARMAN_BIN, else target/release/karman. Each test drives sweep.py as a subprocess on a
LocalCluster of 2 workers, with runs of the small scene (fmu/resources/small.toml, about 3,900
particles) of 0.1 to 0.15 simulated seconds (about 12 s on 2 cores), and the third runs the
error-vs-time study's quick ladder twice, once by `karman study` and once through the driver
(about 30 s).
"""

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from karman_bin import karman_or_skip

import distributed  # noqa: F401  (the driver needs `pip install "dask[distributed]"`)

ROOT = Path(__file__).resolve().parents[2]
KARMAN = karman_or_skip()
SWEEP = ROOT / "examples" / "python" / "sweep.py"
SMALL = str(ROOT / "fmu" / "resources" / "small.toml")

HEAD = ["job", "status", "error", "scene", "set", "t_end_requested"]
# The summary fields of a row that the solver determines (everything but the wall time).
PHYSICS = [
    "re", "t_end", "steps", "threads", "particles_mean", "particles_final", "strouhal_probe",
    "strouhal_lift", "cd_mean", "cl_amplitude", "cl_high_frequency_ratio", "mean_iterations",
    "max_density_error", "mean_density_error", "mass_initial", "mass_in", "mass_out", "mass_final",
]
TIMEOUT = 300  # seconds, for any one subprocess: a hang fails instead of blocking the suite


def sweep(*args):
    """Run sweep.py; (exit status, stdout + stderr)."""
    proc = subprocess.run([sys.executable, str(SWEEP), *map(str, args)], capture_output=True,
                          text=True, timeout=TIMEOUT, cwd=ROOT)
    return proc.returncode, proc.stdout + proc.stderr


def read_csv(path):
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        return r.fieldnames, list(r)


def write_jobs(path, jobs):
    path.write_text(json.dumps(jobs, indent=1))
    return path


def direct_run(job, out):
    """The job's summary from a `karman run` of its own, as the sweep would run it."""
    cmd = [KARMAN, "run", job["scene"], "--out", str(out), "--quiet",
           "--threads", str(job.get("threads", 1))]
    if "t_end" in job:
        cmd += ["--t-end", repr(float(job["t_end"]))]
    for s in job.get("set", []):
        cmd += ["--set", s]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "summary.json").read_text())


def same_value(cell, value):
    if value is None:
        return cell == ""
    return cell != "" and float(cell) == float(value)


def test_sweep_ok_and_failed_jobs_in_order(tmp_path):
    jobs = [
        {"name": "re100", "scene": SMALL, "set": ["fluid.re=100"], "t_end": 0.1},
        {"name": "bad-re", "scene": SMALL, "set": ["fluid.re=-1"], "t_end": 0.1},
        {"name": "re200", "scene": SMALL, "set": ["fluid.re=200"], "t_end": 0.15},
    ]
    out = tmp_path / "sweep"
    status, log = sweep(write_jobs(tmp_path / "jobs.json", jobs), "--out", out,
                        "--karman", KARMAN, "--workers", 2)
    assert status == 1, log  # one job failed
    header, rows = read_csv(out / "sweep.csv")
    assert header[:len(HEAD)] == HEAD
    assert set(PHYSICS) | {"wall_seconds"} <= set(header)
    assert [r["job"] for r in rows] == ["re100", "bad-re", "re200"]
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"], log

    bad = rows[1]
    assert "fluid.re" in bad["error"], bad
    assert bad["set"] == "fluid.re=-1" and bad["t_end_requested"] == "0.1"
    written = json.loads((out / "runs" / "bad-re" / "summary.json").read_text())
    assert written["status"] == "failed" and "fluid.re" in written["error"]
    assert "bad-re" in log and "fluid.re" in log  # the one-line report of the failed job

    for job, row in ((jobs[0], rows[0]), (jobs[2], rows[2])):
        assert row["error"] == ""
        assert float(row["t_end_requested"]) == job["t_end"]
        for f in ("cd_mean", "mean_iterations", "max_density_error", "mass_final"):
            assert math.isfinite(float(row[f])), (job["name"], f, row[f])
        assert float(row["re"]) == float(job["set"][0].split("=")[1])
        assert float(row["wall_seconds"]) > 0
        on_disk = json.loads((out / "runs" / job["name"] / "summary.json").read_text())
        assert on_disk["status"] == "ok"
        direct = direct_run(job, tmp_path / "direct" / job["name"])
        for f in PHYSICS:
            assert same_value(row[f], direct[f]), (job["name"], f, row[f], direct[f])
    assert float(rows[0]["cd_mean"]) != float(rows[2]["cd_mean"])


def test_sweep_worker_that_dies(tmp_path):
    # A stand-in for karman that kills its parent, the Dask worker, when it is given the job
    # `victim`, and is the real karman otherwise.
    fake = tmp_path / "fake-karman"
    fake.write_text(
        f"#!{sys.executable}\n"
        "import os, signal, sys\n"
        "args = sys.argv[1:]\n"
        "out = args[args.index('--out') + 1] if '--out' in args else ''\n"
        "if os.path.basename(out) == 'victim':\n"
        "    os.kill(os.getppid(), signal.SIGKILL)\n"
        "    sys.exit(3)\n"
        f"os.execv({KARMAN!r}, [{KARMAN!r}] + args)\n"
    )
    fake.chmod(0o755)
    jobs = [
        {"name": "first", "scene": SMALL, "t_end": 0.1},
        {"name": "victim", "scene": SMALL, "t_end": 0.1},
        {"name": "last", "scene": SMALL, "set": ["fluid.re=150"], "t_end": 0.1},
    ]
    out = tmp_path / "sweep"
    status, log = sweep(write_jobs(tmp_path / "jobs.json", jobs), "--out", out,
                        "--karman", fake, "--workers", 2, "--allowed-failures", 1)
    assert status == 1, log
    _, rows = read_csv(out / "sweep.csv")
    assert [r["job"] for r in rows] == ["first", "victim", "last"]
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"], log
    assert rows[1]["error"].startswith("worker died"), rows[1]
    for r in (rows[0], rows[2]):
        assert math.isfinite(float(r["cd_mean"])), r
    written = json.loads((out / "runs" / "victim" / "summary.json").read_text())
    assert written["status"] == "failed" and written["error"].startswith("worker died")
    assert written["scene"] == SMALL


def timing_column(name):
    """A column measured with the clock, which differs between two runs of the same job."""
    n = name.lower()
    return "wall" in n or "second" in n or "runtime" in n


def test_study_mode_gives_the_rust_study_rows(tmp_path):
    a, b = tmp_path / "rust", tmp_path / "dask"
    proc = subprocess.run([KARMAN, "study", "error-vs-time", "--quick", "--out", str(a)],
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stderr
    status, log = sweep("--study", "error-vs-time", "--quick", "--out", b,
                        "--karman", KARMAN, "--workers", 2)
    assert status == 0, log
    ha, ra = read_csv(a / "error-vs-runtime.csv")
    hb, rb = read_csv(b / "error-vs-runtime.csv")
    assert ha == hb
    assert ra and len(ra) == len(rb)
    keep = [c for c in ha if not timing_column(c)]

    def norm(cell, out):  # a cell naming a run's folder, in either output folder
        return cell.replace(str(out), "OUT")

    for i, (x, y) in enumerate(zip(ra, rb)):
        for c in keep:
            assert norm(x[c], a) == norm(y[c], b), (i, c, x[c], y[c])
    _, sweep_rows = read_csv(b / "sweep.csv")
    assert sweep_rows and all(r["status"] == "ok" for r in sweep_rows)


def test_study_variant_flags_are_checked(tmp_path):
    # --finest adds error-vs-time's D/d = 20 rung; elsewhere, or with --quick, it is refused
    # before anything runs.
    for args, message in [
        (["--study", "stability", "--finest"], "--finest goes with --study error-vs-time"),
        (["--study", "error-vs-time", "--finest", "--quick"], "exclude each other"),
        (["--finest"], "give a jobs file, or --study NAME"),
    ]:
        status, log = sweep(*args, "--out", tmp_path / "x", "--karman", KARMAN)
        assert status == 2 and message in log, (args, log)
        assert not (tmp_path / "x").exists()


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q", "-rs"]))
