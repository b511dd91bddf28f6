"""Reading a `karman run` output folder: shared by the example scripts beside this file."""

import xml.etree.ElementTree as ET
from pathlib import Path


def series(run: Path) -> Path:
    """The VTK series file of a run folder."""
    return run / "vtk" / "particles.pvd"


def frames(run: Path):
    """(time, path) of every VTK frame of the run's series, in time order."""
    pvd = series(run)
    root = ET.parse(pvd).getroot()
    out = [(float(d.get("timestep")), pvd.parent / d.get("file")) for d in root.iter("DataSet")]
    return sorted(out)
