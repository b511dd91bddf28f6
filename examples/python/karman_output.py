"""Reading a `karman run` output folder: shared by the example scripts beside this file."""

import xml.etree.ElementTree as ET
from pathlib import Path


def frames(run: Path):
    """(time, path) of every VTK frame of `run/vtk/particles.pvd`, in time order."""
    pvd = run / "vtk" / "particles.pvd"
    root = ET.parse(pvd).getroot()
    out = [(float(d.get("timestep")), pvd.parent / d.get("file")) for d in root.iter("DataSet")]
    return sorted(out)
