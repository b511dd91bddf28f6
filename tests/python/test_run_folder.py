"""A repeated `karman run` into the same folder: refused without `--overwrite`, the earlier
run's files untouched; with it, the folder holds the new run's outputs only (a few seconds).

Run with `python -m pytest tests/python/test_run_folder.py`; the karman binary is
$KARMAN_BIN, else target/release/karman.
"""

import json
import subprocess

from karman_bin import SMALL, TIMEOUT, karman_or_skip

KARMAN = karman_or_skip()


def karman_run(out, *extra):
    proc = subprocess.run([KARMAN, "run", SMALL, "--quiet", "--threads", "1", "--t-end", "0.02",
                           "--out", str(out), *map(str, extra)],
                          capture_output=True, text=True, timeout=TIMEOUT)
    return proc.returncode, proc.stderr


def test_a_folder_that_holds_a_run_is_refused_and_kept(tmp_path):
    out = tmp_path / "run"
    status, err = karman_run(out, "--set", "output.vtk_interval=0.01")
    assert status == 0, err
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert "vtk/particles.pvd" in {str(p) for p in before}

    status, err = karman_run(out, "--set", "fluid.re=50.0")
    assert status != 0
    assert "holds an earlier run" in err and "--overwrite" in err, err
    assert "t = 0.02" in err, err  # what the folder holds, from its summary
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before


def test_overwrite_leaves_the_new_run_and_the_users_files(tmp_path):
    out = tmp_path / "run"
    status, err = karman_run(out, "--set", "output.vtk_interval=0.01")
    assert status == 0, err
    (out / "notes.txt").write_text("keep me")

    status, err = karman_run(out, "--overwrite", "--set", "output.vtk_interval=0.0")
    assert status == 0, err
    assert "--overwrite" in err  # it says what it removed
    assert not (out / "vtk").exists()  # the earlier run's frames went with it
    assert (out / "notes.txt").read_text() == "keep me"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["t_end"] >= 0.02
    rows = (out / "forces.csv").read_text().splitlines()
    assert rows[0] == "t,fx,fy,cd,cl" and len(rows) - 1 == summary["steps"]


def test_an_interrupted_run_and_a_users_scene_file_are_refused_too(tmp_path):
    """A run cut off before its summary is a run as well; a scene.toml of one's own, which the
    run would replace with its own, is named."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "scene.toml").write_text("name = \"mine\"\n")
    status, err = karman_run(out)
    assert status != 0
    assert "holds files a run writes (scene.toml)" in err, err
    (out / "solver.csv").write_text("t,dt\n0.01,0.01\n")
    status, err = karman_run(out)
    assert status != 0
    assert "unfinished or interrupted" in err, err
    assert (out / "scene.toml").read_text() == "name = \"mine\"\n"
