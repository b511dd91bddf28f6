"""Total pressure along the outer stream, from a run's mean fields or VTK frames (docs/validation.md).

    python examples/python/outer_stream.py out/box --band 3

Averages the fluid at |y − y_c| > --band (y_c the cylinder's centre, else the domain's middle)
in x bins --bin wide and prints per bin:

* the particles (or grid samples) per step, the mean u, p and B = p/ρ0 + |u|²/2, and the rms
  vorticity (how far the band is from irrotational);
* ∂u/∂t, the least-squares slope of u over the window;
* B − B(x_ref), the total pressure gained from the reference bin (--ref, default the cylinder's
  x), against −∫ ∂u/∂t dx from the same bin: in an irrotational stream, steady or not, the two
  are equal (∂φ/∂t + B is uniform in space), so their difference, the last column, is the total
  pressure the discretisation lost (negative) on the way.

The means come from the run's `mean_fields.csv` (`--set output.mean_fields=0.25`: every step
of the analysis window) when it has one; otherwise, or with --frames, from the VTK frames in
[--from, --to]. Frames sample the pressure's oscillation at f ≈ 1–10 U/D instead of averaging
it, so their means of p and B scatter by several hundredths (the frame-to-frame standard error
is printed); the mean fields do not.

Needs numpy and meshio (`cargo xtask test` installs them into target/venv).
"""

import argparse
import math
import sys
from pathlib import Path

import meshio
import numpy as np
from karman_output import RunFolderError, frames_between, read_scene


def bin_means(x, values, edges, weights=None):
    """Total weight and weighted mean of each value in the bins `edges` of x (NaN where a bin is
    empty)."""
    idx = np.digitize(x, edges) - 1
    ok = (idx >= 0) & (idx < len(edges) - 1)
    w = np.ones(len(x)) if weights is None else weights
    n = np.bincount(idx[ok], weights=w[ok], minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = [np.bincount(idx[ok], weights=(w * v)[ok], minlength=len(edges) - 1) / n
                 for v in values]
    return n, means


class Refusal(Exception):
    """Input the script cannot use; printed, exit status 2."""


def from_mean_fields(path, edges, yc, band):
    """Per bin from `mean_fields.csv`: samples per step, u, ∂u/∂t, p, B, rms ω; the window."""
    lines = path.read_text().splitlines()
    header = lines[0]
    steps = int(header.split()[3]) if header.startswith("# mean over") else 0
    table = np.loadtxt(lines[1:], delimiter=",", skiprows=1, ndmin=2)
    if steps == 0 or table.size == 0:
        raise Refusal(f"{path} holds no samples")
    x, y, n, u, _, p, b, w, dudt = table.T
    sel = np.abs(y - yc) > band
    count, (mu, mdudt, mp, mb, mw2) = bin_means(x[sel], (u[sel], dudt[sel], p[sel], b[sel],
                                                          w[sel] ** 2), edges, weights=n[sel])
    window = header[2:]
    return count / steps, mu, mdudt, mp, mb, np.sqrt(mw2), window, None


def from_frames(run, t0, t1, edges, yc, band, rho0):
    """Per bin from the VTK frames in [t0, t1]; also B's frame-to-frame scatter per bin."""
    series = frames_between(run, t0, t1)
    if len(series) < 2:
        raise Refusal(f"∂u/∂t needs two frames or more in [{t0:g}, {t1:g}], found {len(series)}")
    times, rows = [], []
    for t, path in series:
        m = meshio.read(path)
        data = {k: np.asarray(v) for k, v in m.point_data.items()}
        x, y = m.points[:, 0], m.points[:, 1]
        kind = data["kind"].astype(int).ravel()
        u = data["velocity"]
        p = data["pressure"].ravel()
        sel = (kind == 0) & (np.abs(y - yc) > band)
        b = p / rho0 + 0.5 * (u[:, 0] ** 2 + u[:, 1] ** 2)
        n, means = bin_means(x[sel], (u[sel, 0], p[sel], b[sel],
                                      data["vorticity"].ravel()[sel] ** 2), edges)
        times.append(t)
        rows.append((n, *means))
    n, mu, mp, mb, mw2 = (np.array([r[k] for r in rows]) for k in range(5))
    times = np.array(times)
    if np.ptp(times) == 0.0:
        raise Refusal("the frames all have the same time")
    filled = np.all(n > 0, axis=0)
    dudt = np.full(len(edges) - 1, np.nan)
    if filled.any():
        dudt[filled] = np.polyfit(times, mu[:, filled], 1)[0]
    nan_unless = lambda a: np.where(filled, a, np.nan)
    window = f"{len(series)} frames in [{times[0]:g}, {times[-1]:g}]"
    return (nan_unless(n.mean(0)), nan_unless(mu.mean(0)), dudt, nan_unless(mp.mean(0)),
            nan_unless(mb.mean(0)), nan_unless(np.sqrt(mw2.mean(0))), window, mb)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a `karman run` output folder")
    ap.add_argument("--frames", action="store_true",
                    help="average the VTK frames even if the run has mean_fields.csv")
    ap.add_argument("--from", dest="t0", type=float, default=None, help="first frame time")
    ap.add_argument("--to", dest="t1", type=float, default=None, help="last frame time")
    ap.add_argument("--band", type=float, default=3.0,
                    help="fluid at |y - y_c| beyond this (default 3)")
    ap.add_argument("--bin", dest="width", type=float, default=1.0, help="x bin width (default 1)")
    ap.add_argument("--ref", type=float, default=None,
                    help="x of the reference bin (default the cylinder's centre)")
    args = ap.parse_args(argv)
    try:
        return report(args)
    except (RunFolderError, Refusal) as e:
        print(f"outer_stream: {e}", file=sys.stderr)
        return 2


def report(args):
    if not (args.width > 0.0 and math.isfinite(args.width)):
        raise Refusal("--bin must be a positive width")
    if not (args.band >= 0.0 and math.isfinite(args.band)):
        raise Refusal("--band must be a distance of zero or more")
    scene = read_scene(args.run)
    dom = scene["domain"]
    cyl = scene.get("cylinder")
    yc = cyl["center"][1] if cyl else 0.5 * (dom["y_min"] + dom["y_max"])
    x_ref = args.ref if args.ref is not None else (cyl["center"][0] if cyl else dom["x_min"])
    if args.band >= max(dom["y_max"] - yc, yc - dom["y_min"]):
        raise Refusal(f"--band {args.band:g} leaves no fluid: the domain reaches "
                      f"{dom['y_min']:g} to {dom['y_max']:g} in y, the centre is at {yc:g}")
    rho0 = scene["fluid"].get("density", 1.0)
    # Bins from half a bin inside the domain's ends: the strips hold no fluid particles.
    edges = np.arange(dom["x_min"] + 0.5 * args.width, dom["x_max"] - 0.5 * args.width + 1e-9,
                      args.width)
    if len(edges) < 2:
        raise Refusal(f"--bin {args.width:g} is wider than the domain")
    mean_csv = args.run / "mean_fields.csv"
    if mean_csv.is_file() and not args.frames:
        if args.t0 is not None or args.t1 is not None:
            raise Refusal(f"{mean_csv} is one mean over the analysis window; --from and --to "
                          f"choose frames (add --frames)")
        count, u, dudt, p, b, w_rms, window, per_frame = from_mean_fields(mean_csv, edges, yc,
                                                                          args.band)
        source = f"{mean_csv.name}, {window}"
    else:
        t0 = -math.inf if args.t0 is None else args.t0
        t1 = math.inf if args.t1 is None else args.t1
        count, u, dudt, p, b, w_rms, window, per_frame = from_frames(args.run, t0, t1, edges, yc,
                                                                     args.band, rho0)
        source = f"VTK frames, {window}"
    filled = np.isfinite(b) & np.isfinite(dudt) & (count > 0)
    if not filled.any():
        raise Refusal(f"no fluid at |y - {yc:g}| > {args.band:g} in the window")
    centres = 0.5 * (edges[1:] + edges[:-1])[filled]
    count, u, dudt, p, b, w_rms = (a[filled] for a in (count, u, dudt, p, b, w_rms))
    # −∫ ∂u/∂t dx by the trapezoidal rule between bin centres, from the reference bin.
    unsteady = np.concatenate([[0.0], np.cumsum(0.5 * (dudt[1:] + dudt[:-1]) * np.diff(centres))])
    r = int(np.argmin(np.abs(centres - x_ref)))
    gained = b - b[r]
    expected = -(unsteady - unsteady[r])
    print(f"{args.run}: {source}; fluid at |y - {yc:g}| > {args.band:g}, bins {args.width:g} "
          f"wide, reference bin x = {centres[r]:g}")
    print(f"{'x':>7} {'particles':>9} {'u':>7} {'du/dt':>8} {'p':>7} {'B':>7} {'rms w':>7} "
          f"{'B - B_ref':>10} {'-int du/dt':>10} {'lost':>8}")
    for k in range(len(centres)):
        print(f"{centres[k]:>7.2f} {count[k]:>9.1f} {u[k]:>7.4f} {dudt[k]:>8.4f} "
              f"{p[k]:>7.4f} {b[k]:>7.4f} {w_rms[k]:>7.4f} {gained[k]:>10.4f} "
              f"{expected[k]:>10.4f} {gained[k] - expected[k]:>8.4f}")
    last = len(centres) - 1
    print(f"from x = {centres[r]:g} to {centres[last]:g}: B changes by {gained[last]:.4f}, "
          f"the unsteady term explains {expected[last]:.4f}, lost {gained[last] - expected[last]:.4f}")
    if per_frame is not None:
        # The frames' own scatter of B(x_last) − B(x_ref): what their mean can be trusted to.
        diff = per_frame[:, filled][:, last] - per_frame[:, filled][:, r]
        error = diff.std(ddof=1) / math.sqrt(len(diff))
        print(f"frame-to-frame standard error of that change: {error:.4f} "
              f"(the pressure's oscillation; mean_fields.csv averages every step)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
