"""Compare a multi-resolution run with a fine-only run of the same case (docs/multiresolution.md).

    python examples/python/compare_resolutions.py --multi out/seed --single out/seed-single \
        --time 50 --window-start 40 --out docs/multiresolution

Reads each run's `summary.json`, `scene.toml` and VTK frames (`vtk/particles.pvd`) and writes:

* `vorticity_t50.png`: the vorticity of both runs at --time, one above the other, the buffer
  drawn dotted (the seed's Fig. 3);
* `comparison.json` and a printed table: St (probe, lift), mean Cd, Cl amplitude, wall time,
  particles, and the buffer's vorticity budget measured on the frames from --window-start on:
  - circulation carried downstream: time-mean of sum(|omega| V) over x-bands just inside the
    buffer's downstream fine side and just outside its coarse side; the multi/single ratio of
    each band, and the loss across the buffer against the fine-only run's loss over the same
    distance (vorticity destroyed or created by merging);
  - spurious vorticity: rms vorticity in the buffer upstream of the cylinder, where the flow
    is irrotational (vorticity created by splitting), for both runs.

Needs numpy, matplotlib and meshio (`cargo xtask test` installs them into target/venv).
"""

import argparse
import json
import math
import sys
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import meshio  # noqa: E402
import numpy as np  # noqa: E402
from karman_output import frames  # noqa: E402


def fluid(path: Path):
    """Positions, vorticity and volume of the fluid particles of one frame."""
    m = meshio.read(path)
    d = {k: np.asarray(v).ravel() for k, v in m.point_data.items() if np.asarray(v).ndim <= 2 and k != "velocity"}
    keep = d["kind"] == 0
    vol = d["mass"][keep] / d["density"][keep]
    return m.points[keep, 0], m.points[keep, 1], d["vorticity"][keep], vol


def rounded_rect_outline(b, inset=0.0, n=400):
    """Points on a buffer's outline (inset > 0: the fine side)."""
    x0, x1, y0, y1 = b["x_min"] + inset, b["x_max"] - inset, b["y_min"] + inset, b["y_max"] - inset
    r = max(b.get("corner_radius", 1.0) - inset, 0.0)
    pts = []
    corners = [(x1 - r, y0 + r, -math.pi / 2), (x1 - r, y1 - r, 0.0), (x0 + r, y1 - r, math.pi / 2),
               (x0 + r, y0 + r, math.pi)]
    for cx, cy, a0 in corners:
        for k in range(n // 4 + 1):
            a = a0 + 0.5 * math.pi * k / (n // 4)
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    pts.append(pts[0])
    return np.array(pts)


def depth(b, x, y):
    """Distance into a buffer's rounded rectangle (positive inside), as the solver measures eps."""
    cx, cy = 0.5 * (b["x_min"] + b["x_max"]), 0.5 * (b["y_min"] + b["y_max"])
    r = b.get("corner_radius", 1.0)
    qx = np.abs(x - cx) - (0.5 * (b["x_max"] - b["x_min"]) - r)
    qy = np.abs(y - cy) - (0.5 * (b["y_max"] - b["y_min"]) - r)
    outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0))
    inside = np.minimum(np.maximum(qx, qy), 0)
    return r - outside - inside


def draw(ax, run, t, scene, vrange, title):
    x, y, w, _ = fluid(run)
    tri = ax.tripcolor(x, y, w, shading="gouraud", cmap="RdBu_r", vmin=-vrange, vmax=vrange)
    c = scene.get("cylinder")
    if c:
        ax.add_patch(plt.Circle(tuple(c["center"]), 0.5 * c.get("diameter", 1.0), color="0.4"))
    for b in scene.get("buffers", []):
        for inset in (0.0, b["width"]):
            o = rounded_rect_outline(b, inset)
            ax.plot(o[:, 0], o[:, 1], ":", color="k", lw=1.0)
    d = scene["domain"]
    ax.set_xlim(d["x_min"], d["x_max"])
    ax.set_ylim(d["y_min"], d["y_max"])
    ax.set_aspect("equal")
    ax.set_title(f"{title}, t = {t:g}")
    ax.set_ylabel("y / D")
    return tri


def nearest_frame(run: Path, t: float):
    fs = frames(run)
    return min(fs, key=lambda f: abs(f[0] - t))


def budget(run: Path, buffer, start: float):
    """Time means over the frames from `start` on: sum |omega| V in the x-bands on either side
    of the buffer's downstream part, and rms omega in its upstream part."""
    l = buffer["width"]
    xa = (buffer["x_max"] - l - 1.0, buffer["x_max"] - l)          # fine side, 1 D band
    xb = (buffer["x_max"], buffer["x_max"] + 1.0)                  # coarse side, 1 D band
    ymax = buffer["y_max"] - l
    upstream = []
    band_a, band_b = [], []
    for t, path in frames(run):
        if t < start:
            continue
        x, y, w, v = fluid(path)
        across = np.abs(y) < ymax
        a = across & (x > xa[0]) & (x < xa[1])
        b = across & (x > xb[0]) & (x < xb[1])
        band_a.append(np.sum(np.abs(w[a]) * v[a]))
        band_b.append(np.sum(np.abs(w[b]) * v[b]))
        e = depth(buffer, x, y)
        up = (e > 0) & (e < l) & (x < buffer["x_min"] + l)
        if up.any():
            upstream.append(math.sqrt(np.sum(w[up] ** 2 * v[up]) / np.sum(v[up])))
    if not band_a:
        raise SystemExit(f"{run}: no VTK frames at or after t = {start}")
    return {
        "frames": len(band_a),
        "band_fine_side": [xa[0], xa[1]],
        "band_coarse_side": [xb[0], xb[1]],
        "abs_circulation_fine_side": float(np.mean(band_a)),
        "abs_circulation_coarse_side": float(np.mean(band_b)),
        "rms_vorticity_upstream_buffer": float(np.mean(upstream)) if upstream else None,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--multi", type=Path, required=True, help="output directory of the multi-resolution run")
    p.add_argument("--single", type=Path, required=True, help="output directory of the fine-only run")
    p.add_argument("--time", type=float, default=50.0, help="time of the vorticity picture")
    p.add_argument("--window-start", type=float, default=40.0, help="first frame time of the budget")
    p.add_argument("--out", type=Path, required=True, help="directory for the PNG and comparison.json")
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    runs = {"multi": a.multi, "single": a.single}
    scenes, summaries = {}, {}
    for k, run in runs.items():
        for f in ("summary.json", "scene.toml", "vtk/particles.pvd"):
            if not (run / f).exists():
                raise SystemExit(f"{run}: no {f} (run `karman run SCENE --out {run}` first)")
        summaries[k] = json.loads((run / "summary.json").read_text())
        scenes[k] = tomllib.loads((run / "scene.toml").read_text())
    buffers = scenes["multi"].get("buffers", [])
    if not buffers:
        raise SystemExit(f"{a.multi}: its scene has no buffers")
    vrange = scenes["multi"].get("output", {}).get("vorticity_range", 5.0)

    fig, axes = plt.subplots(2, 1, figsize=(12, 8.5), sharex=True, constrained_layout=True)
    for ax, (k, title) in zip(axes, [("single", "fine particles only"), ("multi", "two resolutions, buffer dotted")]):
        t, path = nearest_frame(runs[k], a.time)
        tri = draw(ax, path, t, scenes[k], vrange, f"{summaries[k]['scene']}: {title}")
    axes[-1].set_xlabel("x / D")
    fig.colorbar(tri, ax=axes, shrink=0.8, label="vorticity ω D / U")
    picture = a.out / f"vorticity_t{a.time:g}.png"
    fig.savefig(picture, dpi=110)

    result = {}
    for k in runs:
        s = summaries[k]
        result[k] = {f: s.get(f) for f in ("scene", "particles_mean", "wall_seconds", "threads", "strouhal_probe",
                                           "strouhal_lift", "cd_mean", "cl_amplitude", "cl_high_frequency_ratio",
                                           "max_density_error")}
        result[k]["split_merge_seconds"] = s.get("stage_seconds", {}).get("split_merge")
        result[k]["buffer_budget"] = budget(runs[k], buffers[-1], a.window_start)
    m, s = result["multi"], result["single"]
    bm, bs = m["buffer_budget"], s["buffer_budget"]

    def ratio(num, den):
        return num / den if den and math.isfinite(num / den) else None

    fine, coarse = "abs_circulation_fine_side", "abs_circulation_coarse_side"
    result["ratios"] = {
        "particles": ratio(m["particles_mean"], s["particles_mean"]),
        "wall_time": ratio(m["wall_seconds"], s["wall_seconds"]),
        fine: ratio(bm[fine], bs[fine]),
        coarse: ratio(bm[coarse], bs[coarse]),
        # Change across the buffer (coarse side / fine side) relative to the fine-only run's
        # change over the same distance: 1 = the buffer neither destroys nor creates vorticity.
        "transmission_vs_fine_only": ratio(ratio(bm[coarse], bm[fine]) or 0.0, ratio(bs[coarse], bs[fine])),
    }
    (a.out / "comparison.json").write_text(json.dumps(result, indent=2))

    def fmt(v, spec=".4f"):
        return "n/a" if v is None else format(v, spec)

    print(f"{'':34}{'single':>12}{'multi':>12}")
    for label, key, spec in [("particles (mean)", "particles_mean", ".0f"), ("wall seconds", "wall_seconds", ".0f"),
                             ("St from vorticity at the probe", "strouhal_probe", ".4f"),
                             ("St from lift", "strouhal_lift", ".4f"), ("mean Cd", "cd_mean", ".4f"),
                             ("Cl amplitude", "cl_amplitude", ".4f"),
                             ("Cl noise ratio", "cl_high_frequency_ratio", ".3f")]:
        print(f"{label:34}{fmt(s[key], spec):>12}{fmt(m[key], spec):>12}")
    for label, key in [("sum|w|V, fine side band", "abs_circulation_fine_side"),
                       ("sum|w|V, coarse side band", "abs_circulation_coarse_side"),
                       ("rms w, upstream buffer", "rms_vorticity_upstream_buffer")]:
        print(f"{label:34}{fmt(bs[key]):>12}{fmt(bm[key]):>12}")
    r = result["ratios"]
    print(f"multi / single: particles {fmt(r['particles'], '.3f')}, wall time {fmt(r['wall_time'], '.3f')}, "
          f"transmission through the buffer vs fine only {fmt(r['transmission_vs_fine_only'], '.3f')}")
    print(f"wrote {picture} and {a.out / 'comparison.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
