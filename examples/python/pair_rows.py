"""Pair-table rows by kind of particle, counted in one VTK frame of a `karman run` (docs/multiresolution.md).

    python examples/python/pair_rows.py out/seed --time 2

The step's loops run over the interacting pairs (j within h_i + h_j of i, i itself included),
so their cost follows the pairs, not the particles. For each kind of particle — free fluid by
level, split/merge pair members, walls and strips — prints how many there are, their mean
row length and their share of all pairs. Smoothing lengths are the scene's h_factor times
each particle's diameter; the y axis wraps where the scene is periodic in y.

Needs numpy and meshio (`cargo xtask test` installs them into target/venv).
"""

import argparse
import sys
from pathlib import Path

import meshio
import numpy as np
from karman_output import RunFolderError, frames_between, read_scene


def row_lengths(x, y, h, period_y):
    """Number of j with |x_i − x_j| < h_i + h_j for every i (self included), on a cell grid."""
    cell = 2.0 * h.max()
    cx = np.floor((x - x.min()) / cell).astype(np.int64)
    cy = np.floor((y - y.min()) / cell).astype(np.int64)
    ny = int(cy.max()) + 1
    key = cx * ny + cy
    order = np.argsort(key, kind="stable")
    sorted_keys = key[order]
    count = np.zeros(len(x), dtype=np.int64)
    for i in range(len(x)):
        found = []
        for a in (-1, 0, 1):
            for b in (-1, 0, 1):
                row = cy[i] + b
                if period_y > 0:
                    row %= ny
                elif not 0 <= row < ny:
                    continue
                k = (cx[i] + a) * ny + row
                lo, hi = np.searchsorted(sorted_keys, [k, k + 1])
                found.append(order[lo:hi])
        j = np.unique(np.concatenate(found))
        dy = y[i] - y[j]
        if period_y > 0:
            dy -= period_y * np.round(dy / period_y)
        count[i] = np.count_nonzero((x[i] - x[j]) ** 2 + dy**2 < (h[i] + h[j]) ** 2)
    return count


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a `karman run` output folder")
    ap.add_argument("--time", type=float, default=None, help="the frame nearest this time (default: the last)")
    args = ap.parse_args(argv)
    try:
        scene = read_scene(args.run)
        series = frames_between(args.run)
    except RunFolderError as e:
        print(f"pair_rows: {e}", file=sys.stderr)
        return 2
    t, path = series[-1] if args.time is None else min(series, key=lambda f: abs(f[0] - args.time))
    dom = scene["domain"]
    period_y = dom["y_max"] - dom["y_min"] if dom.get("y_boundary") == "periodic" else 0.0
    m = meshio.read(path)
    x, y = m.points[:, 0], m.points[:, 1]
    data = {k: np.asarray(v).ravel() for k, v in m.point_data.items()}
    h = scene["particles"]["h_factor"] * data["diameter"]
    count = row_lengths(x, y, h, period_y)
    kind, level, pair = data["kind"].astype(int), data["level"].astype(int), data["pair"].astype(int)
    classes = {f"free, level {k}": (kind == 0) & (pair == 0) & (level == k) for k in np.unique(level)}
    classes["pair members"] = (kind == 0) & (pair != 0)
    classes["walls and strips"] = kind != 0
    total = count.sum()
    print(f"{path.name} (t = {t:g}): {len(x)} particles, {total} pairs, {total / len(x):.2f} per particle")
    print(f"{'particles':>20} {'count':>7} {'pairs per particle':>19} {'share of the pairs':>19}")
    for name, sel in classes.items():
        if sel.any():
            print(f"{name:>20} {sel.sum():>7} {count[sel].mean():>19.2f} {count[sel].sum() / total:>19.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
