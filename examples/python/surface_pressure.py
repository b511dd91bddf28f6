"""Mean pressure coefficient around the cylinder from a run's mean surface or VTK frames (docs/validation.md).

    python examples/python/surface_pressure.py RUN_DIR [--bins 9] [--out CSV]
    python examples/python/surface_pressure.py RUN_DIR --frames [--from T0] [--to T1] ...

Reads `RUN_DIR/scene.toml` and `RUN_DIR/mean_surface.csv` (written by runs with
`output.mean_fields` set: the ring's pressure averaged over every step of the analysis window)
or, without one or with --frames, the frames of `RUN_DIR/vtk/particles.pvd` with t in [T0, T1]
(default: the scene's analysis window to the last frame). Frames sample the pressure's
oscillation at f ≈ 1–10 U/D rather than averaging it: a few of them leave Cp uncertain by about
±0.1. Prints, per angle bin measured from the front stagnation point (0°) to the base (180°),
both sides of the wake together:

    Cp = (p_ring − p_ref) / (½ ρ U²), ρ and U the scene's fluid.density and
    fluid.reference_velocity (as for Cd)

* p_ring: the pressure of the cylinder's outermost ring of wall particles (radius R − d/2), the
  Adami extrapolation of the fluid's — the pressure the force integral uses.
* p_ref: the mean fluid pressure in a slab one diameter inside the inflow (x = x_min + D,
  |y − y_c| > 2 D, away from the body), step by step (frame by frame): the outflow holds
  p = 0, so the level upstream moves with the domain's inflow-to-outflow pressure drop.

Writes a CSV (`theta_deg,cp,samples`) when --out is given. Needs numpy and meshio
(`cargo xtask test` installs them into target/venv). Exits with status 2 and a message on bad
input (no run folder, no cylinder, no frame in the window).
"""

import argparse
import csv
import math
import sys
from pathlib import Path

import meshio
import numpy as np
from karman_output import RunFolderError, frames_between, read_scene

WALL = 1  # `kind` of a wall particle in the VTK frames


def fail(message):
    print(f"surface_pressure: {message}", file=sys.stderr)
    sys.exit(2)


class AngleBins:
    """Cp summed into bins of the angle from the front stagnation point, 0° to 180°."""

    def __init__(self, bins):
        self.edges = np.linspace(0.0, 180.0, bins + 1)
        self.total, self.count = np.zeros(bins), np.zeros(bins, dtype=int)

    def add(self, theta, cp):
        k = np.minimum(np.searchsorted(self.edges, theta, side="right") - 1, len(self.total) - 1)
        np.add.at(self.total, k, cp)
        np.add.at(self.count, k, 1)

    def means(self):
        """Bin centres, mean Cp per bin (0 where empty) and samples per bin."""
        centres = 0.5 * (self.edges[:-1] + self.edges[1:])
        return centres, self.total / np.maximum(self.count, 1), self.count


def mean_surface_cp(path, bins):
    """Cp per angle bin from `mean_surface.csv` (one row per ring particle, both sides)."""
    lines = path.read_text().splitlines()
    header = lines[0]
    rows = [line.split(",") for line in lines[2:] if line]
    if not rows:
        fail(f"{path} lists no ring particle")
    if any(r[2] == "" for r in rows):
        fail(f"{path} has no reference pressure (the domain has no fluid at x = x_min + D, "
             f"|y - y_c| > 2 D): {header}")
    binned = AngleBins(bins)
    binned.add(np.abs(np.array([float(r[0]) for r in rows])), np.array([float(r[2]) for r in rows]))
    return (header[2:], *binned.means())


def ring_cp(run, scene, t0, t1, bins):
    """Cp per angle bin from the VTK frames in [t0, t1], each against its own reference."""
    (cx, cy), diameter = scene["cylinder"]["center"], scene["cylinder"]["diameter"]
    spacing = scene["particles"]["spacing"]
    rho, u_ref = scene["fluid"].get("density", 1.0), scene["fluid"].get("reference_velocity", 1.0)
    x_ref = scene["domain"]["x_min"] + diameter
    ring = 0.5 * diameter - 0.5 * spacing
    if t0 is None:
        t0 = scene.get("analysis", {}).get("start", 0.0)
    window = frames_between(run, t0, math.inf if t1 is None else t1)
    binned = AngleBins(bins)
    for _, path in window:
        m = meshio.read(path)
        x, y = m.points[:, 0] - cx, m.points[:, 1] - cy
        p, kind = np.ravel(m.point_data["pressure"]), np.ravel(m.point_data["kind"])
        r = np.hypot(x, y)
        on_ring = (kind == WALL) & (np.abs(r - ring) < 0.25 * spacing)
        slab = (kind == 0) & (np.abs(m.points[:, 0] - x_ref) < spacing) & (np.abs(y) > 2 * diameter)
        if not on_ring.any() or not slab.any():
            fail(f"{path.name}: no wall ring at r = {ring:g} or no fluid at x = {x_ref:g}")
        cp = (p[on_ring] - p[slab].mean()) / (0.5 * rho * u_ref**2)
        theta = np.degrees(np.arccos(np.clip(-x[on_ring] / r[on_ring], -1.0, 1.0)))
        binned.add(theta, cp)
    return (window, *binned.means())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="output folder of `karman run`")
    ap.add_argument("--frames", action="store_true",
                    help="average the VTK frames even if the run has mean_surface.csv")
    ap.add_argument("--from", dest="t0", type=float, help="first frame time (default: analysis.start)")
    ap.add_argument("--to", dest="t1", type=float, help="last frame time (default: the last frame)")
    ap.add_argument("--bins", type=int, default=9, help="angle bins from 0° to 180° (default 9)")
    ap.add_argument("--out", type=Path, help="CSV to write")
    a = ap.parse_args()
    if a.bins < 1:
        fail(f"--bins must be at least 1, got {a.bins}")
    mean_csv = a.run / "mean_surface.csv"
    try:
        scene = read_scene(a.run)
        if "cylinder" not in scene:
            fail(f"the scene in {a.run} has no cylinder")
        if mean_csv.is_file() and not a.frames:
            if a.t0 is not None or a.t1 is not None:
                fail(f"{mean_csv} is one mean over the analysis window; --from and --to choose "
                     f"frames (add --frames)")
            window, theta, cp, count = mean_surface_cp(mean_csv, a.bins)
            print(f"{a.run}: {mean_csv.name}, {window}")
        else:
            frames, theta, cp, count = ring_cp(a.run, scene, a.t0, a.t1, a.bins)
            print(f"{a.run}: {len(frames)} frames, t = {frames[0][0]:g} to {frames[-1][0]:g}")
    except RunFolderError as e:
        fail(str(e))
    print("theta (deg) " + " ".join(f"{t:6.0f}" for t in theta))
    print("Cp          " + " ".join("     -" if n == 0 else f"{c:6.2f}" for c, n in zip(cp, count)))
    if a.out:
        with open(a.out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["theta_deg", "cp", "samples"])
            # A bin no ring particle falls in (coarse rings, many bins) has no value, not NaN.
            w.writerows((f"{t:g}", "" if n == 0 else f"{c:.6g}", n) for t, c, n in zip(theta, cp, count))


if __name__ == "__main__":
    main()
