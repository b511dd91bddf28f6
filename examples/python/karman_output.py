"""Reading a `karman run` output folder: shared by the example scripts beside this file."""

import math
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path


class RunFolderError(Exception):
    """What a folder lacks to be read as a `karman run` output; the scripts print it and exit 2."""


def series(run: Path) -> Path:
    """The VTK series file of a run folder."""
    return run / "vtk" / "particles.pvd"


def frames(run: Path):
    """(time, path) of every VTK frame of the run's series, in time order."""
    pvd = series(run)
    root = ET.parse(pvd).getroot()
    out = [(float(d.get("timestep")), pvd.parent / d.get("file")) for d in root.iter("DataSet")]
    return sorted(out)


def read_scene(run: Path) -> dict:
    """The scene the run was made with (its `scene.toml`)."""
    path = run / "scene.toml"
    if not path.is_file():
        raise RunFolderError(f"no run folder at {run} (no scene.toml)")
    return tomllib.loads(path.read_text())


def frames_between(run: Path, t0: float = -math.inf, t1: float = math.inf):
    """(time, path) of the run's frames with t0 <= t <= t1, in time order; at least one."""
    if not series(run).is_file():
        raise RunFolderError(f"no VTK series at {series(run)} (set output.vtk_interval)")
    window = [(t, f) for t, f in frames(run) if t0 <= t <= t1]
    if not window:
        raise RunFolderError(f"no VTK frame in {run} with t in [{t0:g}, {t1:g}]")
    return window
