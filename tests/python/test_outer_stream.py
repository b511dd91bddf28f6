"""Tests of examples/python/outer_stream.py (total pressure along the outer stream).

Run with `python -m pytest tests/python/test_outer_stream.py`. The first tests write frames and
mean fields of a flow whose answer is known; the others use the karman binary ($KARMAN_BIN,
else target/release/karman) on the small scene started in the free stream (about 3 s each).
"""

import re
import subprocess

import meshio
import numpy as np
import pytest
from karman_bin import ROOT, SMALL, karman_or_skip, karman_run, run_script, started_small_run

SCRIPT = ROOT / "examples" / "python" / "outer_stream.py"
ROW = re.compile(r"^\s*(-?[\d.]+)\s+([\d.]+)(\s+-?[\d.]+){8}\s*$", re.M)
TOTAL = re.compile(r"from x = (-?[\d.]+) to (-?[\d.]+): B changes by (-?[\d.]+), "
                   r"the unsteady term explains (-?[\d.]+), lost (-?[\d.]+)")


def script(*args):
    return run_script(SCRIPT, *args)


def write_run(folder, times, u_of, p_of, domain=(-4.0, 12.0, -4.0, 4.0)):
    """A run folder with a scene.toml and VTK frames of fluid particles on a lattice carrying
    the velocity (u_of(t), 0) and the pressure p_of(x, t)."""
    x0, x1, y0, y1 = domain
    (folder / "vtk").mkdir(parents=True)
    (folder / "scene.toml").write_text(
        f'name = "synthetic"\n[fluid]\nre = 100.0\n[domain]\nx_min = {x0}\nx_max = {x1}\n'
        f"y_min = {y0}\ny_max = {y1}\n[cylinder]\ncenter = [0.0, 0.0]\ndiameter = 1.0\n")
    xs, ys = np.meshgrid(np.arange(x0 + 0.05, x1, 0.1), np.arange(y0 + 0.05, y1, 0.1))
    points = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    n = len(points)
    entries = []
    for k, t in enumerate(times):
        name = f"particles_{k:05}.vtu"
        velocity = np.zeros((n, 3))
        velocity[:, 0] = u_of(t)
        meshio.write_points_cells(
            folder / "vtk" / name, points, [("vertex", np.arange(n).reshape(-1, 1))],
            point_data={"velocity": velocity, "pressure": p_of(points[:, 0], t),
                        "vorticity": np.zeros(n), "kind": np.zeros(n, dtype=np.int32)})
        entries.append(f'<DataSet timestep="{t}" group="" part="0" file="{name}"/>')
    (folder / "vtk" / "particles.pvd").write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n<Collection>\n'
        + "\n".join(entries) + "\n</Collection>\n</VTKFile>\n")
    return folder


A, LAM = 0.01, 0.002


def accelerating_stream(folder):
    """A uniform stream speeding up as U = 1 + a t obeys the unsteady Bernoulli equation with
    p = −a x − U²/2; a further −λ x is a loss."""
    return write_run(folder, [0.0, 1.0, 2.0, 3.0], lambda t: 1.0 + A * t,
                     lambda x, t: -A * x - 0.5 * (1.0 + A * t) ** 2 - LAM * x)


def add_mean_fields(run, times):
    """The same stream's mean_fields.csv over `times`, on cells 0.5 wide."""
    xs, ys = np.meshgrid(np.arange(-3.75, 12.0, 0.5), np.arange(-3.75, 4.0, 0.5))
    x, y = xs.ravel(), ys.ravel()
    u = 1.0 + A * np.mean(times)
    u2 = np.mean([(1.0 + A * t) ** 2 for t in times])
    p = -A * x - 0.5 * u2 - LAM * x
    rows = [f"{x[k]},{y[k]},{4 * len(times)},{u},0,{p[k]},{p[k] + 0.5 * u2},0,{A}"
            for k in range(len(x))]
    (run / "mean_fields.csv").write_text(
        f"# mean over {len(times)} steps, t = 0e0 to 3e0, cells 5e-1 wide\n"
        "x,y,samples,u,v,p,total_pressure,vorticity,dudt\n" + "\n".join(rows) + "\n")


def check_known_answer(text):
    a, lam = A, LAM
    rows = [tuple(float(v) for v in m.group(0).split()) for m in ROW.finditer(text)]
    assert [r[0] for r in rows] == [float(x) for x in range(-3, 12)], text
    for x, _, u, dudt, _, _, w, gained, unsteady, lost in rows:
        assert abs(u - 1.015) < 1e-4 and abs(dudt - a) < 1e-4 and w == 0.0, text
        assert abs(gained + (a + lam) * x) < 2e-4, text
        assert abs(unsteady + a * x) < 2e-4, text
        assert abs(lost + lam * x) < 2e-4, text
    x_ref, x_end, gained, unsteady, lost = map(float, TOTAL.search(text).groups())
    assert (x_ref, x_end) == (0.0, 11.0), text
    assert abs(unsteady + 0.11) < 2e-4 and abs(lost + 0.022) < 2e-4, text


def test_the_unsteady_term_and_a_loss_are_told_apart_in_frames(tmp_path):
    """Read from the frames, bin by bin; the frames' scatter of the change is zero here."""
    status, text = script(accelerating_stream(tmp_path / "run"), "--band", "3")
    assert status == 0, text
    assert "VTK frames, 4 frames in [0, 3]" in text, text
    check_known_answer(text)
    assert "standard error of that change: 0.0000" in text, text


def test_the_mean_fields_are_read_before_the_frames(tmp_path):
    """With a mean_fields.csv the same figures come from it (every grid sample weighted by its
    count); --frames goes back to the frames, and --from without --frames is refused."""
    run = accelerating_stream(tmp_path / "run")
    add_mean_fields(run, [0.0, 1.0, 2.0, 3.0])
    status, text = script(run, "--band", "3")
    assert status == 0, text
    assert "mean_fields.csv, mean over 4 steps" in text and "standard error" not in text, text
    check_known_answer(text)
    status, text = script(run, "--band", "3", "--frames")
    assert status == 0 and "VTK frames" in text, text
    status, text = script(run, "--from", "1")
    assert status == 2 and "--frames" in text, text


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    return started_small_run(karman_or_skip(), tmp_path_factory.mktemp("outer") / "run")


def test_a_real_run_is_read(small_run):
    """The small scene (8 x 5) at |y| > 1.5: the stream upstream runs at about the inflow's
    speed, faster beside the cylinder (blockage), and B is finite everywhere."""
    status, text = script(small_run, "--from", "0.1", "--band", "1.5")
    assert status == 0, text
    rows = {float(m.group(0).split()[0]): [float(v) for v in m.group(0).split()[1:]]
            for m in ROW.finditer(text)}
    assert sorted(rows) == [-2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0], text
    assert all(all(np.isfinite(v)) and v[0] > 10 for v in rows.values()), text
    assert 0.9 < rows[-2.0][1] < 1.1 and rows[0.0][1] > rows[-2.0][1], text
    assert TOTAL.search(text), text


def test_a_run_with_mean_fields_is_read(tmp_path):
    """`output.mean_fields` makes the run write the means of every step of the analysis
    window; the script reads them: the samples per step match the band's particle count."""
    run = karman_run(karman_or_skip(), SMALL, tmp_path / "run",
                     0.3, 'initial.velocity="inflow"', "inflow.ramp_time=0.0",
                     "output.mean_fields=0.25", "analysis.start=0.1")
    header = (run / "mean_fields.csv").read_text().splitlines()[:2]
    steps = re.match(r"# mean over (\d+) steps, t = ([\d.e-]+) to ([\d.e-]+)", header[0])
    assert steps and int(steps[1]) in (20, 21, 22), header
    assert abs(float(steps[2]) - 0.1) < 0.011 and abs(float(steps[3]) - 0.3) < 1e-6, header
    assert header[1] == "x,y,samples,u,v,p,total_pressure,vorticity,dudt", header
    status, text = script(run, "--band", "1.5")
    assert status == 0 and "mean_fields.csv" in text, text
    rows = [[float(v) for v in m.group(0).split()] for m in ROW.finditer(text)]
    assert len(rows) == 7 and all(190 < r[1] < 210 for r in rows), text
    assert all(0.9 < r[2] < 1.3 and np.isfinite(r[5]) for r in rows), text


def test_bad_input_is_refused_with_a_message(small_run, tmp_path):
    status, text = script(tmp_path / "missing")
    assert status == 2 and "no run folder" in text, text
    status, text = script(small_run, "--from", "0.25", "--band", "1.5")
    assert status == 2 and "two frames or more" in text, text
    status, text = script(small_run, "--band", "3")
    assert status == 2 and "leaves no fluid" in text, text
    status, text = script(small_run, "--band", "1.5", "--bin", "0")
    assert status == 2 and "--bin" in text, text


def test_a_failed_run_keeps_its_means_up_to_the_last_good_step(tmp_path):
    """A run that goes unstable (inflow 4 U, density error bound 0.17) still writes its mean
    fields and surface, over the steps before the failed one."""
    out = tmp_path / "run"
    proc = subprocess.run([karman_or_skip(), "run", SMALL, "--quiet", "--threads", "1", "--t-end", "2",
                           "--out", str(out), "--set", "analysis.start=0", "--set",
                           "output.mean_fields=0.5", "--set", "inflow.u=4", "--set",
                           "solver.density_error_limit=0.17"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 1 and "unstable" in proc.stderr, proc.stderr
    steps = re.match(r"# mean over (\d+) steps, t = [\d.e-]+ to ([\d.e-]+)",
                     (out / "mean_fields.csv").read_text())
    assert steps, (out / "mean_fields.csv").read_text()[:200]
    solver = (out / "solver.csv").read_text().splitlines()
    assert int(steps[1]) == len(solver) - 1, (steps[0], len(solver))
    assert float(steps[2]) == float(solver[-1].split(",")[0]), (steps[0], solver[-1])
    assert (out / "mean_surface.csv").read_text().startswith(f"# mean over {steps[1]} steps")
