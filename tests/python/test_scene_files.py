"""Scene files with a `base` on the command line: `karman scene FILE` prints the merged scene,
`karman run FILE` runs it and keeps it in the run's scene.toml, and a bad base is an error
with its cause (a few seconds).

Run with `python -m pytest tests/python/test_scene_files.py`; the karman binary is
$KARMAN_BIN, else target/release/karman.
"""

import subprocess
import tomllib

from karman_bin import TIMEOUT, karman_or_skip, karman_run

KARMAN = karman_or_skip()


def karman(*args):
    proc = subprocess.run([KARMAN, *map(str, args)], capture_output=True, text=True,
                          timeout=TIMEOUT)
    return proc.returncode, proc.stdout, proc.stderr


def test_scene_prints_a_file_with_its_base_merged_in(tmp_path):
    (tmp_path / "common.toml").write_text('base = "re100-compact"\n[time]\nt_end = 3.0\n')
    case = tmp_path / "cases" / "wide.toml"
    case.parent.mkdir()
    case.write_text('base = "../common.toml"\n[domain]\ny_min = -8.0\ny_max = 8.0\n')
    status, out, err = karman("scene", case)
    assert status == 0, err
    merged = tomllib.loads(out)
    status, base_text, _ = karman("scene", "re100-compact")
    base = tomllib.loads(base_text)
    assert merged["name"] == "wide"
    assert merged["time"]["t_end"] == 3.0
    assert (merged["domain"]["y_min"], merged["domain"]["y_max"]) == (-8.0, 8.0)
    # What the file does not give is the built-in scene's.
    assert merged["domain"]["x_min"] == base["domain"]["x_min"]
    assert merged["fluid"]["re"] == base["fluid"]["re"]


def test_a_run_keeps_the_merged_scene(tmp_path):
    case = tmp_path / "short.toml"
    case.write_text('base = "re100-compact"\n[domain]\nx_min = -3.0\nx_max = 5.0\n'
                    'y_min = -2.5\ny_max = 2.5\n[[probes]]\nx = 3.0\ny = 0.0\n')
    out = karman_run(KARMAN, case, tmp_path / "run", 0.02)
    kept = tomllib.loads((out / "scene.toml").read_text())
    assert kept["name"] == "short"
    assert "base" not in kept
    assert kept["probes"] == [{"x": 3.0, "y": 0.0}]
    # The kept scene runs as it is, with no base to look for.
    status, printed, err = karman("scene", out / "scene.toml")
    assert status == 0, err
    assert tomllib.loads(printed) == kept


def test_bad_bases_are_errors_with_their_cause(tmp_path):
    missing = tmp_path / "missing.toml"
    missing.write_text('base = "no-such.toml"\n')
    status, out, err = karman("run", missing, "--out", tmp_path / "never")
    assert status != 0 and out == ""
    assert "no-such.toml" in err and "neither a built-in scene" in err
    assert not (tmp_path / "never").exists()
    loop = tmp_path / "loop.toml"
    loop.write_text('base = "loop.toml"\n')
    status, _, err = karman("scene", loop)
    assert status != 0 and "cycle" in err
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "seed"\n[fluid]\nre = -1.0\n')
    status, _, err = karman("scene", bad)
    assert status != 0 and "fluid.re" in err
