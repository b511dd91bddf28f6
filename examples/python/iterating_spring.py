"""A light spring-mounted cylinder: explicit coupling diverges, an iterated (implicit) master converges.

The case is the one of spring_cylinder.py: a cylinder on a spring in y,

    m y'' + c y' + k y = Fy          (per unit span; D = U = rho = 1 in the built-in scenes)

in the karman FMU's flow, the flow computed in the cylinder's frame: the master sets
inflow_v = -vy and frame_ay = ay (every fluid particle feels -ay) and reads the lift Fy.

Why a light cylinder is hard. The pressure answers an acceleration of the frame at once with the
added-mass force Fy = -m_a ay; for a 2D cylinder m_a = rho pi D^2 / 4. Measured in this solver:
Fy / frame_ay = -0.46 (m_a = 0.59 rho pi D^2 / 4) during the explicit blow-up at m* = 0.3 and
h = 0.01, rising to 0.93 and 1.04 rho pi D^2 / 4 at h = 0.02 and 0.05 (the response builds up
within a step).
With the mass ratio m* = m / (rho pi D^2 / 4):

* explicit (staggered) coupling, as spring_cylinder.py: a step runs with the inputs of its start
  (frame_ay = ay_n, inflow_v = -vy_n), then the structure advances with the Fy that step
  returned (semi-implicit Euler). The acceleration of step n+1 is then about -(m_a/m) times the
  one of step n: for a light cylinder it alternates in sign and grows geometrically, in about the
  same number of steps whatever h (measured at h = 0.01: m* = 0.5 diverges by t = 0.41, 0.6 does
  not by t = 1).
  The loop stops when |ay| > --a-max or |y| > --y-max or the FMU discards the step.
* iterated (strongly coupled, implicit) coupling: per communication step the master saves the
  FMU state (fmi2GetFMUstate), guesses the step's acceleration a (the interface quantity), sets
  frame_ay = a (held over the step, the end-of-step acceleration of the structure) and
  inflow_v = -(vy_n + vy_{n+1}) / 2 (the step's mean velocity), runs fmi2DoStep, reads Fy and
  solves the structure implicitly with Newmark gamma = 1, beta = 1/2 (first order, unconditionally
  stable):

      m a + c vy_{n+1} + k y_{n+1} = Fy_{n+1},   vy_{n+1} = vy_n + h a,
      y_{n+1} = y_n + h vy_n + h^2 a / 2.

  With a constant frame_ay over the step the frame's velocity changes by exactly h a =
  vy_{n+1} - vy_n, so the fluid and the structure agree on the kinematics. The structure's answer
  a~ is compared with the guess a; while |a~ - a| > max(rtol |a~|, atol) (by default 1e-5 and
  1e-6 U^2/D, above what the fluid resolves: see RTOL below) the FMU state is set back
  (fmi2SetFMUstate) and the step is repeated with a <- a + omega (a~ - a), omega by Aitken's
  dynamic relaxation (Kuettler & Wall 2008): omega_{i+1} = -omega_i r_i (r_{i+1} - r_i) /
  (r_{i+1} - r_i)^2 with r = a~ - a; the first omega of a step is |omega| of the previous step's
  last iteration (omega0 for the first step), |omega| is clipped to omega_max. Without relaxation
  the fixed point a -> a~ has the slope about -m_a/m (about -2 at m* = 0.3) and
  diverges as well. The saved state is freed once the step is accepted; a step still not
  converged after --max-iter iterations is reported.

    python examples/python/iterating_spring.py --fmu target/fmu/karman.fmu --mass-ratio 0.3 \\
        --t-end 1 --dt 0.01 --scheme both --out out/iterating_spring

writes explicit.csv and iterated.csv (t, y, vy, ay, Fy, iterations) in --out and, if matplotlib
is installed, iterating_spring.png comparing them. Exit status 0 when the run did what was asked
(a detected divergence of the explicit loop is an expected outcome); 1 when the iterated master
failed (a step not converged, a bound exceeded or a step discarded by the FMU).
"""

import argparse
import csv
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

RHO, DIAMETER, SPEED = 1.0, 1.0, 1.0  # the built-in scenes' reference values
COLUMNS = ["t", "y", "vy", "ay", "Fy", "iterations"]
# The cylinder is released at rest from this displacement (D), a free-decay test: the spring's
# force then drives the coupling from the first step. The packed flow at rest is symmetric to
# round-off; a cylinder released from y = 0 meets a lift of 1e-9, on which any master converges in
# one iteration.
Y0 = 0.1
# The iteration's default tolerances, |a~ - a| <= max(RTOL |a~|, ATOL), sit above what the fluid
# resolves. Fy of a step is smooth in the step's frame_ay down to relative changes of 1e-4 and
# rough below 1e-5: changes of 1e-6 in a move Fy by +-6e-8 at random (measured at h = 0.05,
# m* = 0.3, a = 0.035), which is a~ to about 3e-7 U^2/D. (Most likely the solver's single-precision
# pair data, 7 digits.)
# A tighter tolerance (1e-6, 1e-8 before) stalls there for 25 iterations at h >= 0.02.
RTOL, ATOL = 1e-5, 1e-6


@dataclass
class Spring:
    """m y'' + c y' + k y = F from the mass ratio, reduced velocity U/(f_n D) and damping ratio."""

    mass_ratio: float
    reduced_velocity: float = 5.0
    damping_ratio: float = 0.01

    def __post_init__(self):
        self.m = self.mass_ratio * RHO * math.pi * DIAMETER**2 / 4
        fn = SPEED / (self.reduced_velocity * DIAMETER)
        self.k = self.m * (2 * math.pi * fn) ** 2
        self.c = 2 * self.damping_ratio * math.sqrt(self.k * self.m)

    def implicit(self, y, vy, h, force):
        """Newmark gamma = 1, beta = 1/2: the step's acceleration a and (y, vy) at its end."""
        a = (force - self.c * vy - self.k * (y + h * vy)) / (self.m + self.c * h + self.k * h * h / 2)
        return a, y + h * vy + h * h * a / 2, vy + h * a


class Fluid:
    """The karman FMU, instantiated with a logger that keeps its messages."""

    def __init__(self, fmu_path, scene="small.toml", re=100.0, name="karman", unzipped=None):
        md = read_model_description(fmu_path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.log = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped or extract(fmu_path),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.setString([self.vr["scene"]], [scene])
        self.fmu.setReal([self.vr["Re"]], [re])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def _logger(self, env, instance, status, category, message):
        self.log.append(message.decode(errors="replace"))

    def step(self, h, inflow_v, frame_ay, rollback_follows=False):
        """One communication step from self.t; returns Fy. Raises FMICallException if refused."""
        vr = self.vr
        self.fmu.setReal([vr["inflow_u"], vr["inflow_v"], vr["frame_ay"]], [SPEED, inflow_v, frame_ay])
        self.fmu.doStep(self.t, h, noSetFMUStatePriorToCurrentPoint=not rollback_follows)
        self.t += h
        return self.fmu.getReal([vr["Fy"]])[0]

    def close(self):
        try:
            self.fmu.terminate()
        except FMICallException:
            pass  # an instance in the error state: it can still be freed
        self.fmu.freeInstance()


@dataclass
class Result:
    scheme: str
    rows: list = field(default_factory=list)  # (t, y, vy, ay, Fy, iterations), accepted steps only
    stopped: str = ""  # why the run stopped before t_end ("" = it reached t_end)
    t_stop: float = float("nan")  # the time of the step that was refused or out of bounds
    unconverged: list = field(default_factory=list)  # iterated: times of steps at the iteration cap
    residuals: list = field(default_factory=list)  # iterated: |a~ - a| of each accepted step

    @property
    def finished(self):
        return not self.stopped

    def iterations(self):
        return [r[5] for r in self.rows]


def _bounds(y, ay, a_max, y_max):
    values = (y, ay)
    if not all(math.isfinite(x) for x in values):
        return "non-finite structure state"
    if abs(ay) > a_max:
        return f"|ay| = {abs(ay):.3g} > {a_max:g}"
    if abs(y) > y_max:
        return f"|y| = {abs(y):.3g} > {y_max:g}"
    return ""


def _refused(fluid, e):
    reason = fluid.log[-1] if fluid.log else "no message"
    return f"the FMU refused the inputs or the step ({e}): {reason}"


def run_explicit(fluid, spring, h, t_end, a_max=50.0, y_max=2.0, y0=Y0):
    """spring_cylinder.py's loop: inputs of a step from its start, semi-implicit Euler after it."""
    res = Result("explicit")
    y, vy, ay = y0, 0.0, 0.0
    for _ in range(int(round(t_end / h))):
        t_next = fluid.t + h
        try:
            fy = fluid.step(h, -vy, ay)
        except FMICallException as e:
            res.stopped, res.t_stop = _refused(fluid, e), t_next
            return res
        if not math.isfinite(fy):
            res.stopped, res.t_stop = "non-finite Fy", t_next
            return res
        ay_new = (fy - spring.c * vy - spring.k * y) / spring.m
        vy_new = vy + h * ay_new
        y_new = y + h * vy_new
        bad = _bounds(y_new, ay_new, a_max, y_max)
        if bad:
            res.stopped, res.t_stop = bad, fluid.t
            return res
        y, vy, ay = y_new, vy_new, ay_new
        res.rows.append((fluid.t, y, vy, ay, fy, 1))
    return res


def run_iterated(fluid, spring, h, t_end, rtol=RTOL, atol=ATOL, max_iter=25, omega0=0.5,
                 omega_max=1.0, a_max=50.0, y_max=2.0, aitken=True, y0=Y0):
    """Strong coupling: per step, iterate frame_ay = a with FMU rollbacks and Aitken relaxation
    (aitken=False: a constant relaxation factor omega0, for comparison)."""
    res = Result("iterated")
    y, vy, ay = y0, 0.0, 0.0
    omega_last = omega0
    for _ in range(int(round(t_end / h))):
        t0 = fluid.t
        saved = fluid.fmu.getFMUstate()
        try:
            a = ay  # predictor: the previous step's acceleration
            omega = min(abs(omega_last), omega_max) if aitken else omega0
            r_prev = None
            converged = False
            for it in range(1, max_iter + 1):
                if it > 1:
                    fluid.fmu.setFMUstate(saved)
                    fluid.t = t0
                vy_guess = vy + h * a
                try:
                    fy = fluid.step(h, -(vy + vy_guess) / 2, a, rollback_follows=True)
                except FMICallException as e:
                    res.stopped, res.t_stop = _refused(fluid, e) + f" (iteration {it})", t0 + h
                    return res
                if not math.isfinite(fy):
                    res.stopped, res.t_stop = f"non-finite Fy (iteration {it})", t0 + h
                    return res
                a_s, y_s, vy_s = spring.implicit(y, vy, h, fy)
                r = a_s - a
                if abs(r) <= max(rtol * abs(a_s), atol):
                    converged = True
                    break
                if aitken and r_prev is not None and r != r_prev:
                    omega = -omega * r_prev / (r - r_prev)  # Aitken, scalar form
                    omega = math.copysign(min(abs(omega), omega_max), omega)
                r_prev = r
                a = a + omega * r
                if not abs(a) <= a_max:  # the iteration itself runs away (also catches NaN)
                    res.stopped, res.t_stop = (f"the iteration diverged: guess |a| = {abs(a):.3g} > "
                                               f"{a_max:g} at iteration {it}"), t0 + h
                    return res
            omega_last = omega
        finally:
            fluid.fmu.freeFMUstate(saved)
        if not converged:
            res.unconverged.append(fluid.t)
        # Accept the structure's answer to the fluid's last force (|a_s - a| is the interface error).
        bad = _bounds(y_s, a_s, a_max, y_max)
        if bad:
            res.stopped, res.t_stop = bad, fluid.t
            return res
        y, vy, ay = y_s, vy_s, a_s
        res.residuals.append(abs(r))
        res.rows.append((fluid.t, y, vy, ay, fy, it))
    return res


def explicit_growth(rows, last=3):
    """The explicit loop's measured instability: (median of ay_{n+1}/ay_n over the last steps,
    slope of Fy of a step against its input frame_ay = ay of the step before, least squares over
    the same steps, i.e. minus the added mass the fluid answered with)."""
    pairs = [(rows[i - 1][3], rows[i][3], rows[i][4]) for i in range(max(1, len(rows) - last), len(rows))]
    ratios = sorted(a1 / a0 for a0, a1, _ in pairs if a0 != 0.0)
    sxx = sum(a0 * a0 for a0, _, _ in pairs)
    slope = sum(a0 * f for a0, _, f in pairs) / sxx if sxx > 0 else float("nan")
    return (ratios[len(ratios) // 2] if ratios else float("nan")), slope


def write_csv(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        w.writerows(rows)


def summary(res, spring, t_end):
    lines = []
    last = res.rows[-1] if res.rows else None
    if res.scheme == "explicit":
        if res.stopped:
            lines.append(f"explicit: DIVERGED at t = {res.t_stop:.3f} ({res.stopped}) after "
                         f"{len(res.rows)} accepted steps")
            g, slope = explicit_growth(res.rows)
            if math.isfinite(g) and math.isfinite(slope):
                m_a = RHO * math.pi * DIAMETER**2 / 4
                lines.append(f"explicit: over the last accepted steps ay_(n+1)/ay_n = {g:+.2f} (median) and "
                             f"Fy/frame_ay = {slope:+.3f}, i.e. added mass {-slope / m_a:.2f} rho pi D^2/4; "
                             f"-m_a/m = {slope / spring.m:+.2f}")
        else:
            lines.append(f"explicit: no divergence detected up to t = {t_end:g}")
    else:
        its = res.iterations()
        if its:
            lines.append(f"iterated: {len(its)} steps, iterations per step mean {sum(its) / len(its):.2f}, "
                         f"max {max(its)}; largest accepted |a~ - a| = {max(res.residuals):.2e}")
        if res.unconverged:
            lines.append(f"iterated: NOT CONVERGED in {len(res.unconverged)} steps (first at t = "
                         f"{res.unconverged[0]:.3f})")
        if res.stopped:
            lines.append(f"iterated: FAILED at t = {res.t_stop:.3f} ({res.stopped})")
    if last is not None:
        amp = max(abs(r[3]) for r in res.rows)
        lines.append(f"{res.scheme}: last accepted t = {last[0]:.3f}: y = {last[1]:+.4e} D, "
                     f"vy = {last[2]:+.4e} U, ay = {last[3]:+.4e}; max |y| = "
                     f"{max(abs(r[1]) for r in res.rows):.3e} D, max |ay| = {amp:.3e} U^2/D")
    return lines


def plot(path, results, spring, args):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no picture")
        return False
    style = {"explicit": dict(color="tab:red", marker=".", lw=1.0),
             "iterated": dict(color="tab:blue", lw=1.5)}
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8, 9))
    for res in results:
        if not res.rows:
            continue
        t = [r[0] for r in res.rows]
        label = res.scheme
        if res.scheme == "explicit" and res.stopped:
            label += f" (diverged, stopped at t = {res.t_stop:.2f})"
        axes[0].semilogy(t, [max(abs(r[3]), 1e-12) for r in res.rows], label=label, **style[res.scheme])
        if res.scheme == "explicit" and res.stopped:
            axes[0].axvline(res.t_stop, color="tab:red", ls="--", lw=0.8)
        axes[1].plot(t, [r[1] for r in res.rows], label=res.scheme, **style[res.scheme])
        axes[2].plot(t, [r[4] for r in res.rows], label=res.scheme, **style[res.scheme])
        if res.scheme == "iterated":
            its = res.iterations()
            axes[3].plot(t, its, color="tab:blue", marker=".", ms=3, lw=0.8,
                         label=f"iterated: mean {sum(its) / len(its):.2f}, max {max(its)}")
            axes[3].legend(loc="lower right", fontsize=8)
    axes[0].axhline(args.a_max, color="k", ls=":", lw=1, label=f"bound |ay| = {args.a_max:g}")
    axes[0].set_ylabel("|ay|  (U²/D)")
    axes[0].set_ylim(top=args.a_max * 10)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"light spring-mounted cylinder: m* = {spring.mass_ratio}, U* = "
                      f"{spring.reduced_velocity}, ζ = {spring.damping_ratio}, Re = {args.re}, h = {args.dt}")
    axes[1].set_ylabel("y  (D)")
    axes[2].set_ylabel("Fy  (ρU²D)")
    axes[3].set_ylabel("iterations / step")
    axes[3].set_xlabel("t  (D/U)")
    axes[3].set_ylim(0, max([max(r.iterations()) for r in results if r.rows and r.scheme == "iterated"],
                            default=1) + 1)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default="target/fmu/karman.fmu")
    ap.add_argument("--scene", default="small.toml", help="scene parameter (built-in name or a file in resources/)")
    ap.add_argument("--re", type=float, default=100.0)
    ap.add_argument("--mass-ratio", type=float, default=0.3, help="m / (rho pi D^2 / 4)")
    ap.add_argument("--reduced-velocity", type=float, default=5.0, help="U / (f_n D)")
    ap.add_argument("--damping-ratio", type=float, default=0.01)
    ap.add_argument("--y0", type=float, default=Y0, help="the cylinder's displacement at t = 0 (D), released at rest")
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--dt", type=float, default=0.01, help="communication step h")
    ap.add_argument("--scheme", choices=["explicit", "iterated", "both"], default="both")
    ap.add_argument("--rtol", type=float, default=RTOL, help="iterated: relative tolerance on a")
    ap.add_argument("--atol", type=float, default=ATOL, help="iterated: absolute tolerance on a (U²/D)")
    ap.add_argument("--max-iter", type=int, default=25, help="iterated: iterations per step at most")
    ap.add_argument("--omega0", type=float, default=0.5, help="iterated: first relaxation factor")
    ap.add_argument("--a-max", type=float, default=50.0, help="divergence bound on |ay| (U²/D)")
    ap.add_argument("--y-max", type=float, default=2.0, help="divergence bound on |y| (D)")
    ap.add_argument("--out", default="out/iterating_spring", help="output directory")
    args = ap.parse_args(argv)
    if not (args.dt > 0 and args.t_end > 0 and args.mass_ratio > 0):
        ap.error("--dt, --t-end and --mass-ratio must be > 0")

    spring = Spring(args.mass_ratio, args.reduced_velocity, args.damping_ratio)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    schemes = ["explicit", "iterated"] if args.scheme == "both" else [args.scheme]
    unzipped = extract(args.fmu)
    results = []
    for scheme in schemes:
        fluid = Fluid(args.fmu, args.scene, args.re, name=scheme, unzipped=unzipped)
        try:
            if scheme == "explicit":
                res = run_explicit(fluid, spring, args.dt, args.t_end, args.a_max, args.y_max,
                                   y0=args.y0)
            else:
                res = run_iterated(fluid, spring, args.dt, args.t_end, args.rtol, args.atol,
                                   args.max_iter, args.omega0, a_max=args.a_max, y_max=args.y_max,
                                   y0=args.y0)
        finally:
            fluid.close()
        results.append(res)
        write_csv(out / f"{scheme}.csv", res.rows)
        for line in summary(res, spring, args.t_end):
            print(line)
        print(f"wrote {out / (scheme + '.csv')}")
    png = out / "iterating_spring.png"
    if plot(png, results, spring, args):
        print(f"wrote {png}")
    failed = any(r.scheme == "iterated" and (r.stopped or r.unconverged) for r in results)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
