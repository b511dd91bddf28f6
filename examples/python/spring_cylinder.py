"""A cylinder on a spring (mass-spring-damper in y) in the karman FMU's flow.

The FMU simulates the flow in the cylinder's frame. With the cylinder at y(t), velocity
vy = y', acceleration ay = y'', the fluid sees the inflow (U, -vy) and feels -ay: the master sets
inflow_v = -vy and frame_ay = ay each communication step, reads the lift Fy and advances

    m y'' + c y' + k y = Fy          (per unit span)

with semi-implicit Euler (explicit coupling: the inputs of a step are those of its start).

    python examples/python/spring_cylinder.py --fmu target/fmu/karman.fmu --t-end 2 --out spring.png

Writes spring.csv next to the picture, and the PNG if matplotlib is installed.
"""

import argparse
import csv
import math
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default="target/fmu/karman.fmu")
    ap.add_argument("--scene", default="small.toml", help="scene parameter (built-in name or a file in resources/)")
    ap.add_argument("--re", type=float, default=100.0)
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--dt", type=float, default=0.01, help="communication step")
    ap.add_argument("--mass-ratio", type=float, default=2.0, help="m / (rho pi D^2 / 4)")
    ap.add_argument("--reduced-velocity", type=float, default=5.0, help="U / (f_n D)")
    ap.add_argument("--damping-ratio", type=float, default=0.01)
    ap.add_argument("--out", default="spring.png")
    args = ap.parse_args()

    rho, diameter, speed = 1.0, 1.0, 1.0  # the built-in scenes' reference values
    m = args.mass_ratio * rho * math.pi * diameter**2 / 4
    fn = speed / (args.reduced_velocity * diameter)
    k = m * (2 * math.pi * fn) ** 2
    c = 2 * args.damping_ratio * math.sqrt(k * m)

    md = read_model_description(args.fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(args.fmu),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="spring")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setString([vr["scene"]], [args.scene])
    fmu.setReal([vr["Re"]], [args.re])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()

    y, vy, ay, t = 0.0, 0.0, 0.0, 0.0
    rows = []
    steps = int(round(args.t_end / args.dt))
    for _ in range(steps):
        fmu.setReal([vr["inflow_u"], vr["inflow_v"], vr["frame_ay"]], [speed, -vy, ay])
        fmu.doStep(t, args.dt)
        t += args.dt
        fy, cl = fmu.getReal([vr["Fy"], vr["Cl"]])
        ay = (fy - c * vy - k * y) / m
        vy += args.dt * ay
        y += args.dt * vy
        if not all(math.isfinite(x) for x in (fy, cl, y, vy, ay)):
            raise SystemExit(f"non-finite values at t = {t}")
        rows.append((t, y, vy, fy, cl))
    fmu.terminate()
    fmu.freeInstance()

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "y", "vy", "Fy", "Cl"])
        w.writerows(rows)
    print(f"t = {t:.3f}: y = {y:+.3e} D, max |y| = {max(abs(r[1]) for r in rows):.3e} D; "
          f"wrote {out.with_suffix('.csv')}")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no picture")
        return
    ts = [r[0] for r in rows]
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    a1.plot(ts, [r[1] for r in rows])
    a1.set_ylabel("y / D")
    a1.set_title(f"spring-mounted cylinder, m* = {args.mass_ratio}, U* = {args.reduced_velocity}, Re = {args.re}")
    a2.plot(ts, [r[4] for r in rows], color="tab:red")
    a2.set_ylabel("Cl")
    a2.set_xlabel("t")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
