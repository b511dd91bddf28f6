"""Tests of examples/python/iterating_spring.py: a light spring-mounted cylinder (m* = 0.3) in the
karman FMU's flow, explicit coupling against the iterated (implicit) master.

Run with `python -m pytest tests/python/test_iterating_spring.py` (about 15 s); the FMU's path can
be given in the environment variable KARMAN_FMU, as for test_fmu.py. Every run uses the small
scene shipped in the FMU (about 3,900 particles) and lasts at most 0.5 simulated seconds.
"""

import csv
import importlib.util
import math
import os
import tempfile
from pathlib import Path

from fmpy import extract

ROOT = Path(__file__).resolve().parents[2]
FMU = os.environ.get("KARMAN_FMU", str(ROOT / "target" / "fmu" / "karman.fmu"))
H = 0.01
A_MAX = 50.0


def _load_example():
    spec = importlib.util.spec_from_file_location(
        "iterating_spring", ROOT / "examples" / "python" / "iterating_spring.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ex = _load_example()
_unzipped = None


def fluid(name="karman"):
    global _unzipped
    if _unzipped is None:
        _unzipped = extract(FMU)
    return ex.Fluid(FMU, "small.toml", 100.0, name=name, unzipped=_unzipped)


def run(scheme, mass_ratio=0.3, t_end=0.3, h=H, **kw):
    f = fluid(scheme)
    try:
        spring = ex.Spring(mass_ratio)
        if scheme == "explicit":
            return ex.run_explicit(f, spring, h, t_end, a_max=A_MAX, **kw), spring
        return ex.run_iterated(f, spring, h, t_end, a_max=A_MAX, **kw), spring
    finally:
        f.close()


def all_finite(rows):
    return all(math.isfinite(x) for r in rows for x in r)


def test_explicit_coupling_diverges_and_is_stopped():
    res, spring = run("explicit", t_end=0.5)
    # Stopped well before t_end on the bound, with a finite history and a readable reason.
    assert res.stopped.startswith("|ay| = "), res.stopped
    assert 0.05 < res.t_stop < 0.5, res.t_stop
    assert all_finite(res.rows) and len(res.rows) >= 5
    assert all(abs(r[3]) <= A_MAX for r in res.rows)
    # It is the added-mass instability: the acceleration alternates in sign and grows by about
    # -m_a/m per step, the fluid answering frame_ay with about -rho pi D^2 / 4.
    growth, slope = ex.explicit_growth(res.rows)
    assert -2.5 < growth < -1.3, growth
    m_a = math.pi / 4
    assert -1.1 * m_a < slope < -0.4 * m_a, slope
    last = [abs(r[3]) for r in res.rows[-6:]]
    assert all(b > a for a, b in zip(last, last[1:])), last
    text = "\n".join(ex.summary(res, spring, 0.5))
    assert "DIVERGED at t = " in text and "nan" not in text.lower(), text


def test_heavy_cylinder_explicit_stays_bounded():
    # The detection is not triggered by any run: at m* = 4 the explicit loop is stable.
    res, _ = run("explicit", mass_ratio=4.0, t_end=0.3)
    assert res.finished, res.stopped
    assert len(res.rows) == 30 and all_finite(res.rows)
    assert max(abs(r[3]) for r in res.rows) < 0.5


def test_iterated_master_converges_for_the_same_parameters():
    res, spring = run("iterated", t_end=0.3)
    assert res.finished, res.stopped
    assert res.unconverged == []
    assert len(res.rows) == 30 and all_finite(res.rows)
    its = res.iterations()
    assert max(its) <= 8 and sum(its) / len(its) <= 5, its
    assert min(its) >= 2  # every step was actually iterated (at least one rollback)
    # Bounded far below the explicit loop's blow-up.
    assert max(abs(r[3]) for r in res.rows) < 1.0
    # Each accepted step satisfies the implicit structure equation with the fluid's Fy...
    y_prev, vy_prev = ex.Y0, 0.0  # released at rest from the example's displacement
    for t, y, vy, ay, fy, _ in res.rows:
        assert abs(vy - (vy_prev + H * ay)) < 1e-15
        assert abs(y - (y_prev + H * vy_prev + H * H * ay / 2)) < 1e-15
        assert abs(spring.m * ay + spring.c * vy + spring.k * y - fy) < 1e-12
        y_prev, vy_prev = y, vy
    # ...and its interface error is within the tolerance.
    assert all(r <= max(ex.RTOL * abs(row[3]), ex.ATOL) for r, row in zip(res.residuals, res.rows))


def test_iterated_master_converges_over_long_communication_steps():
    # h = 0.05, five fluid steps per communication step: the explicit loop diverges by t = 0.3
    # here as well, and every iterated step converges within the default tolerances. (With a
    # tolerance below the fluid's resolution, 1e-6 |a| and 1e-8, the steps ending at t = 0.1 and
    # 0.2 stalled for 25 iterations: docs/stability.md.)
    explicit, _ = run("explicit", t_end=0.5, h=0.05)
    assert explicit.stopped.startswith("|ay| = ") and explicit.t_stop <= 0.35, explicit.stopped
    res, _ = run("iterated", t_end=0.5, h=0.05)
    assert res.finished, res.stopped
    assert res.unconverged == [] and len(res.rows) == 10 and all_finite(res.rows)
    its = res.iterations()
    assert max(its) <= 8 and sum(its) / len(its) <= 6, its
    assert all(r <= max(ex.RTOL * abs(row[3]), ex.ATOL) for r, row in zip(res.residuals, res.rows))
    assert max(abs(r[3]) for r in res.rows) < 1.0


def test_iterated_solution_does_not_depend_on_the_relaxation():
    # A converged fixed point is one trajectory: constant relaxation (slower) must find the same.
    aitken, _ = run("iterated", t_end=0.1)
    constant, _ = run("iterated", t_end=0.1, aitken=False, omega0=0.4, max_iter=40)
    assert aitken.finished and constant.finished and not constant.unconverged
    assert sum(constant.iterations()) > sum(aitken.iterations())
    allowed = 0.0
    for a, c in zip(aitken.rows, constant.rows):
        # Each step stops within its tolerance max(rtol |a|, atol) (ex.RTOL, ex.ATOL) of its fixed
        # point, and the two trajectories' differences carry over to the next steps through the
        # fluid's state: allow the sum of the tolerances of the steps taken so far. A step with a
        # large |a| leaves a difference that a later step with a small |a| inherits (measured
        # with the tolerances 1e-6, 1e-8 of before: 1.5e-7 at step 9, where |a| = 0.0028, after
        # |a| = 0.13 at step 3; the sum was 3.8e-7).
        allowed += max(ex.RTOL * abs(a[3]), ex.ATOL)
        assert abs(a[3] - c[3]) <= allowed, (a, c, allowed)
        assert abs(a[1] - c[1]) <= 1e-9, (a, c)


def test_unrelaxed_iteration_diverges_too():
    # Without relaxation the fixed point a -> a~ has the slope -m_a/m < -1: it runs away.
    res, _ = run("iterated", t_end=0.05, aitken=False, omega0=1.0, max_iter=40)
    assert not res.finished
    assert "iteration diverged" in res.stopped or "refused" in res.stopped, res.stopped
    assert all_finite(res.rows)


def test_rollback_reproduces_a_step_bitwise():
    f = fluid("rollback")
    try:
        for k in range(5):
            f.step(H, -0.01 * k, 0.1 * (-1) ** k)
        names = ["Fx", "Fy", "Cl", "probe_vorticity"]
        vrs = [f.vr[n] for n in names]
        saved = f.fmu.getFMUstate()
        t0 = f.t
        f.step(H, -0.02, 0.37, rollback_follows=True)
        first = f.fmu.getReal(vrs)
        # Another input in between, then the first one again from the saved state.
        f.fmu.setFMUstate(saved)
        f.t = t0
        f.step(H, 0.05, -1.3, rollback_follows=True)
        other = f.fmu.getReal(vrs)
        f.fmu.setFMUstate(saved)
        f.t = t0
        f.step(H, -0.02, 0.37, rollback_follows=True)
        again = f.fmu.getReal(vrs)
        f.fmu.freeFMUstate(saved)
        assert other[1] != first[1]  # the input changes the answer...
        assert again == first  # ...and the rollback is exact: same bits
        # And the run goes on from there.
        f.step(H, -0.02, 0.37)
        assert math.isfinite(f.fmu.getReal([f.vr["Fy"]])[0])
    finally:
        f.close()


def test_command_line_writes_csvs_and_exits_0(capsys):
    out = tempfile.mkdtemp(prefix="karman-iterating-")
    status = ex.main(["--fmu", FMU, "--mass-ratio", "0.3", "--t-end", "0.25", "--dt", str(H),
                      "--scheme", "both", "--out", out])
    text = capsys.readouterr().out
    assert status == 0, text
    assert "explicit: DIVERGED at t = " in text and "nan" not in text.lower(), text
    for scheme, steps in [("explicit", None), ("iterated", 25)]:
        with open(Path(out) / f"{scheme}.csv") as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == ex.COLUMNS
        values = [[float(x) for x in r] for r in rows[1:]]
        assert all_finite(values), scheme
        if steps is not None:
            assert len(values) == steps
        else:
            assert 5 <= len(values) < 25
    try:
        import matplotlib  # noqa: F401
        assert (Path(out) / "iterating_spring.png").stat().st_size > 10000
    except ImportError:
        pass


if __name__ == "__main__":
    import sys
    import pytest
    sys.exit(pytest.main([__file__, "-q"]))
