"""What the Python tests share: the karman binary they run ($KARMAN_BIN, else
target/release/karman), short runs of it, and running an example script."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SMALL = str(ROOT / "fmu" / "resources" / "small.toml")
TIMEOUT = 300


def karman_or_skip():
    """Absolute path of the binary. Without one the calling test module is skipped, unless
    $KARMAN_BIN asked for it explicitly (cargo xtask test): then it fails instead."""
    karman = os.environ.get("KARMAN_BIN") or str(ROOT / "target" / "release" / "karman")
    karman = os.path.abspath(shutil.which(karman) or karman)
    if not (os.path.isfile(karman) and os.access(karman, os.X_OK)):
        if os.environ.get("KARMAN_BIN"):
            raise RuntimeError(f"KARMAN_BIN={karman} is not an executable")
        pytest.skip(f"no karman binary at {karman} (cargo build --release, or set KARMAN_BIN)",
                    allow_module_level=True)
    return karman


def karman_run(karman, scene, out, t_end, *settings):
    """`karman run SCENE` on one thread to t_end into `out`, with `--set` for each setting;
    it must succeed."""
    sets = [a for s in settings for a in ("--set", s)]
    subprocess.run([karman, "run", str(scene), "--quiet", "--threads", "1", "--t-end", str(t_end),
                    "--out", str(out), *sets], check=True, timeout=TIMEOUT)
    return out


def started_small_run(karman, out):
    """The small scene started in the free stream, 0.3 time units with a frame every 0.1."""
    return karman_run(karman, SMALL, out, 0.3, 'initial.velocity="inflow"', "inflow.ramp_time=0.0",
                      "output.vtk_interval=0.1")


def run_script(script, *args):
    """Run an example script with this Python: (exit status, stdout + stderr)."""
    proc = subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True,
                          text=True, timeout=TIMEOUT)
    return proc.returncode, proc.stdout + proc.stderr
