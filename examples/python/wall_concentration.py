"""The particle concentration next to the cylinder, from a run's VTK frames (docs/validation.md).

    python examples/python/wall_concentration.py out/box --from 10 --to 20

Lind et al.'s shifting moves each fluid particle by δr = −D ∇C with C_i = Σ_j V_j W_ij, over
fluid and wall particles alike (V_j = m_j / ρ_j for fluid, m_j / ρ_rest for the wall, as the
solver takes them; ρ_rest = ρ0 Σ W d² on a square lattice, the fluid's summation density at
rest). For the fluid particles in bands one spacing wide around the body, averaged over
the frames in [--from, --to], this prints:

* how many particles a band holds and their mean distance s from the surface;
* C, and the wall particles' share of it;
* the radial component of ∇C (outward +, times the spacing d), split into the wall's share
  and the fluid's: a positive total means the shift pushes the band towards the body;
* the mean summation density and the mean radial velocity (outward +);
* for the first band, the wall's share of ∇C against the same integral over the solid annulus
  the wall rings stand for (a polar quadrature): how well the rings represent the solid.

Needs numpy and meshio (`cargo xtask test` installs them into target/venv).
"""

import argparse
import math
import sys
from pathlib import Path

import meshio
import numpy as np
from karman_output import RunFolderError, frames_between, read_scene


def wendland(r, h):
    """W(r, h) and (1/r) dW/dr of the 2D Wendland C2 kernel, support 2h."""
    q = r / h
    alpha = 7.0 / (4.0 * math.pi * h * h)
    t = np.clip(1.0 - 0.5 * q, 0.0, None)
    return alpha * t**4 * (2.0 * q + 1.0), -5.0 * alpha * t**3 / (h * h)


def lattice_density_factor(h_factor):
    """Σ_j W_ij d² over a square lattice of spacing d with h = h_factor d (self included)."""
    reach = math.ceil(2.0 * h_factor) + 1
    i, j = np.meshgrid(np.arange(-reach, reach + 1), np.arange(-reach, reach + 1))
    return wendland(np.hypot(i, j).astype(float), h_factor)[0].sum()


def solid_share(s, radius, depth, h, n_r=200, n_t=2000):
    """∂C/∂r and C of the continuum annulus [radius − depth, radius] at distance s outside it."""
    edges = np.linspace(radius - depth, radius, n_r + 1)
    rc = 0.5 * (edges[1:] + edges[:-1])
    th = (np.arange(n_t) + 0.5) * 2.0 * math.pi / n_t
    r, t = np.meshgrid(rc, th)
    area = r * (edges[1] - edges[0]) * 2.0 * math.pi / n_t
    dx, dy = radius + s - r * np.cos(t), -r * np.sin(t)
    w, g = wendland(np.hypot(dx, dy), h)
    return (g * dx * area).sum(), (w * area).sum()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a `karman run` output folder")
    ap.add_argument("--from", dest="t0", type=float, default=0.0, help="first frame time")
    ap.add_argument("--to", dest="t1", type=float, default=math.inf, help="last frame time")
    ap.add_argument("--bands", type=int, default=4, help="bands one spacing wide (default 4)")
    args = ap.parse_args(argv)
    if args.bands < 1:
        print("wall_concentration: --bands must be at least 1", file=sys.stderr)
        return 2
    try:
        scene = read_scene(args.run)
        series = frames_between(args.run, args.t0, args.t1)
    except RunFolderError as e:
        print(f"wall_concentration: {e}", file=sys.stderr)
        return 2
    cyl = scene.get("cylinder")
    if cyl is None:
        print("wall_concentration: the scene has no cylinder", file=sys.stderr)
        return 2
    d = scene["particles"]["spacing"]
    h_factor = scene["particles"]["h_factor"]
    rho_rest = scene["fluid"].get("density", 1.0) * lattice_density_factor(h_factor)
    (cx, cy), radius = cyl["center"], 0.5 * cyl["diameter"]
    layers = cyl.get("wall_layers", 3)
    nb = args.bands
    keys = ("n", "s", "c", "c_wall", "g_wall", "g_fluid", "rho", "v_r", "solid_g", "first_g")
    acc = {k: np.zeros(nb) for k in keys}
    solid_table = None
    for _, path in series:
        m = meshio.read(path)
        data = {k: np.asarray(v) for k, v in m.point_data.items()}
        x, y = m.points[:, 0] - cx, m.points[:, 1] - cy
        kind = data["kind"].astype(int).ravel()
        rho, mass = data["density"].ravel(), data["mass"].ravel()
        h = h_factor * data["diameter"].ravel()
        vel = data["velocity"]
        volume = np.where(kind == 1, mass / rho_rest, mass / rho)
        r = np.hypot(x, y)
        reach = 2.0 * h.max()
        near = np.where((kind == 0) & (r < radius + nb * d))[0]
        candidates = np.where(r < radius + nb * d + reach)[0]
        if solid_table is None:
            s_grid = np.linspace(0.0, 1.0, 21) * d
            solid_table = np.array([solid_share(s, radius, layers * d, h_factor * d)[0] for s in s_grid])
        for i in near:
            dx, dy = x[i] - x[candidates], y[i] - y[candidates]
            dist = np.hypot(dx, dy)
            hij = 0.5 * (h[i] + h[candidates])
            inside = dist < 2.0 * hij
            j = candidates[inside]
            w, g = wendland(dist[inside], hij[inside])
            ex, ey = x[i] / r[i], y[i] / r[i]
            radial = g * (dx[inside] * ex + dy[inside] * ey) * volume[j]
            wall = kind[j] == 1
            b = min(int((r[i] - radius) / d), nb - 1)
            acc["n"][b] += 1
            acc["s"][b] += r[i] - radius
            acc["c"][b] += (volume[j] * w).sum()
            acc["c_wall"][b] += (volume[j] * w)[wall].sum()
            acc["g_wall"][b] += radial[wall].sum()
            acc["g_fluid"][b] += radial[~wall].sum()
            acc["rho"][b] += rho[i]
            acc["v_r"][b] += vel[i, 0] * ex + vel[i, 1] * ey
            if b == 0:
                acc["solid_g"][b] += np.interp(r[i] - radius, s_grid, solid_table)
    print(f"{args.run}: {len(series)} frames in [{series[0][0]:g}, {series[-1][0]:g}], d = {d}, "
          f"bands of 1 d from the surface (r = {radius})")
    print(f"{'band':>6} {'particles':>9} {'s/d':>6} {'C':>7} {'C wall':>7} "
          f"{'dC/dr·d: wall':>14} {'fluid':>8} {'total':>8} {'density':>8} {'v_r':>8}")
    frames_n = len(series)
    for b in range(nb):
        n = acc["n"][b]
        if n == 0:
            continue
        gw, gf = acc["g_wall"][b] / n * d, acc["g_fluid"][b] / n * d
        print(f"{b}-{b + 1} d {n / frames_n:>9.1f} {acc['s'][b] / n / d:>6.3f} {acc['c'][b] / n:>7.4f} "
              f"{acc['c_wall'][b] / n:>7.4f} {gw:>14.4f} {gf:>8.4f} {gw + gf:>8.4f} "
              f"{acc['rho'][b] / n:>8.4f} {acc['v_r'][b] / n:>8.4f}")
    if acc["n"][0] > 0:
        n = acc["n"][0]
        print(f"first band, wall's share of dC/dr·d: the rings {acc['g_wall'][0] / n * d:.4f}, "
              f"the solid annulus they stand for {acc['solid_g'][0] / n * d:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
