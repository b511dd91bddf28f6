"""Tests of the karman FMU (target/fmu/karman.fmu, built by `cargo xtask fmu`) through fmpy.

Run with `python -m pytest tests/python` or `python tests/python/test_fmu.py`; the FMU's path can
be given in the environment variable KARMAN_FMU. All runs use the small scene shipped in the
FMU's resources (about 3,900 particles) and last a fraction of a simulated second.
"""

import math
import os
import shutil
import tempfile
from ctypes import c_double, byref
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2LastSuccessfulTime,
)
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parents[2]
FMU = os.environ.get("KARMAN_FMU", str(ROOT / "target" / "fmu" / "karman.fmu"))
SMALL = {"scene": "small.toml", "Re": 100.0}

EXPECTED = {
    "inflow_u": "input", "inflow_v": "input", "frame_ax": "input", "frame_ay": "input",
    "Fx": "output", "Fy": "output", "Cd": "output", "Cl": "output",
    "probe_vorticity": "output", "particle_count": "output",
    "Re": "parameter", "d_small": "parameter", "multiresolution": "parameter",
    "scene": "parameter", "output_dir": "parameter", "vtk_interval": "parameter",
}

_unzipped = None


def unzipped():
    global _unzipped
    if _unzipped is None:
        _unzipped = extract(FMU)
    return _unzipped


class Slave:
    """An instance of the FMU with its log captured."""

    def __init__(self, name="karman", **params):
        self.md = read_model_description(FMU)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        from fmpy import calloc, free
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped(),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=False)
        self.t = 0.0
        self.params = dict(SMALL, **params)

    def _logger(self, env, instance, status, category, message):
        self.log.append((status, message.decode()))

    def set(self, **values):
        for name, value in values.items():
            vr = [self.vr[name]]
            if isinstance(value, bool):
                self.fmu.setBoolean(vr, [value])
            elif isinstance(value, str):
                self.fmu.setString(vr, [value])
            else:
                self.fmu.setReal(vr, [float(value)])

    def initialize(self):
        self.fmu.setupExperiment(startTime=0.0)
        self.set(**self.params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def real(self, name):
        return self.fmu.getReal([self.vr[name]])[0]

    def step(self, h):
        self.fmu.doStep(self.t, h)
        self.t += h

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def test_validate():
    assert validate_fmu(FMU) == []


def test_variables_and_flags():
    md = read_model_description(FMU)
    assert md.fmiVersion == "2.0"
    assert md.coSimulation.modelIdentifier == "karman"
    cs = md.coSimulation
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    found = {v.name: v.causality for v in md.modelVariables}
    assert found == EXPECTED
    types = {v.name: v.type for v in md.modelVariables}
    assert types["particle_count"] == "Integer"
    assert types["multiresolution"] == "Boolean"
    assert types["scene"] == "String" and types["output_dir"] == "String"


def test_simulate_with_ramped_inflow():
    t = np.array([0.0, 0.1, 0.2])
    signals = np.array(list(zip(t, [0.0, 0.5, 1.0])), dtype=[("time", np.float64), ("inflow_u", np.float64)])
    result = simulate_fmu(FMU, start_time=0.0, stop_time=0.2, output_interval=0.02,
                          start_values=SMALL, input=signals,
                          output=["Fx", "Fy", "Cd", "Cl", "probe_vorticity", "particle_count"])
    assert len(result) >= 10
    for name in ["Fx", "Fy", "Cd", "Cl", "probe_vorticity"]:
        assert np.all(np.isfinite(result[name])), name
    assert np.all(result["particle_count"] > 3000)
    assert abs(result["time"][-1] - 0.2) < 1e-9


def test_coupling_drives_inflow_and_reads_lift():
    s = Slave().initialize()
    lift = []
    for k in range(10):
        s.set(inflow_u=min(1.0, 0.1 * (k + 1)), inflow_v=0.05)
        s.step(0.01)
        lift.append(s.real("Cl"))
    assert all(math.isfinite(c) for c in lift)
    assert s.fmu.getInteger([s.vr["particle_count"]])[0] > 3000
    assert abs(s.fmu.getRealStatus(fmi2LastSuccessfulTime) - 0.1) < 1e-12
    # Variable communication step sizes.
    s.step(0.003)
    s.step(0.017)
    assert math.isfinite(s.real("Cd"))
    s.close()


def test_fmu_state_replays_bitwise():
    s = Slave().initialize()
    s.set(inflow_u=1.0, inflow_v=0.1)
    for _ in range(3):
        s.step(0.01)
    state = s.fmu.getFMUstate()
    t0 = s.t

    def run():
        out = []
        for k in range(3):
            s.set(frame_ay=0.1 * k)
            s.step(0.01)
            out.append((s.real("Fx"), s.real("Fy"), s.real("Cl"), s.real("probe_vorticity")))
        return out

    first = run()
    s.fmu.setFMUstate(state)
    s.t = t0
    assert run() == first
    # Through bytes, into the same instance and into another one.
    data = s.fmu.serializeFMUstate(state)
    assert len(data) > 1000
    copy = s.fmu.deSerializeFMUstate(data)
    s.fmu.setFMUstate(copy)
    s.t = t0
    assert run() == first
    other = Slave(name="other").initialize()
    restored = other.fmu.deSerializeFMUstate(data)
    other.fmu.setFMUstate(restored)
    other.t = t0
    s, saved = other, s
    assert run() == first
    s = saved
    other.fmu.freeFMUstate(restored)
    other.close()
    s.fmu.freeFMUstate(copy)
    s.fmu.freeFMUstate(state)
    s.close()


def test_multiresolution_switches_the_seed_scenes_buffers():
    counts = {}
    for multi in (True, False):
        s = Slave(scene="seed", Re=1000.0, multiresolution=multi).initialize()
        s.step(0.01)
        counts[multi] = s.fmu.getInteger([s.vr["particle_count"]])[0]
        assert math.isfinite(s.real("Cd"))
        s.close()
    # The paper's counts: 17,800 with the buffer, 29,700 fine only (within 5 %).
    assert abs(counts[True] - 17800) < 0.05 * 17800, counts
    assert abs(counts[False] - 29700) < 0.05 * 29700, counts


def test_a_scene_runs_its_own_re_and_spacing_unless_they_are_set():
    # small.toml says re = 100 and spacing = 0.1; the parameters' start values are the default
    # scene's (1000, 0.1). Not set, the scene's own are run, and read back as run.
    s = Slave()
    s.params = {"scene": "small.toml"}
    s.initialize()
    assert (s.real("Re"), s.real("d_small")) == (100.0, 0.1)
    own = s.fmu.getInteger([s.vr["particle_count"]])[0]
    s.step(0.01)
    assert math.isfinite(s.real("Cd"))
    s.close()
    # Set, they override the scene's.
    s = Slave(Re=250.0, d_small=0.125).initialize()
    assert (s.real("Re"), s.real("d_small")) == (250.0, 0.125)
    coarse = s.fmu.getInteger([s.vr["particle_count"]])[0]
    assert coarse < 0.8 * own, (coarse, own)
    s.step(0.01)
    assert math.isfinite(s.real("Cd"))
    s.close()


def test_wrong_state_and_bad_values_are_rejected():
    s = Slave()
    try:
        s.fmu.doStep(0.0, 0.01)
        raise AssertionError("fmi2DoStep before initialization was accepted")
    except FMICallException as e:
        assert e.status == 3
    assert any("illegal call sequence" in m for _, m in s.log), s.log
    s.initialize()
    for bad in [dict(Re=200.0), dict(scene="re100")]:
        try:
            s.set(**bad)
            raise AssertionError(f"{bad} was accepted in step mode")
        except FMICallException:
            pass
    for bad in [dict(inflow_u=-1.0), dict(inflow_u=float("nan")), dict(frame_ax=float("inf"))]:
        try:
            s.set(**bad)
            raise AssertionError(f"{bad} was accepted")
        except FMICallException:
            pass
    for h in [0.0, -0.01]:
        try:
            s.fmu.doStep(0.0, h)
            raise AssertionError(f"h = {h} was accepted")
        except FMICallException:
            pass
    s.step(0.01)
    assert math.isfinite(s.real("Cl"))
    s.close()


def test_unstable_step_is_discarded_and_outputs_stay_finite():
    s = Slave().initialize()
    s.step(0.01)
    before = [s.real(n) for n in ["Fx", "Fy", "Cd", "Cl"]]
    s.set(frame_ay=1e9)
    try:
        s.fmu.doStep(s.t, 0.1)
        raise AssertionError("the unstable step was accepted")
    except FMICallException as e:
        assert e.status in (2, 3)  # fmi2Discard (or fmi2Error)
    assert any("unstable" in m for _, m in s.log), s.log
    after = [s.real(n) for n in ["Fx", "Fy", "Cd", "Cl"]]
    assert after == before and all(math.isfinite(x) for x in after)
    # The instance can go on from where it was.
    s.set(frame_ay=0.0)
    s.step(0.01)
    assert math.isfinite(s.real("Cl"))
    s.close()


def test_bad_scene_fails_initialization_with_a_reason():
    s = Slave(scene="no-such-scene")
    try:
        s.initialize()
        raise AssertionError("an unknown scene was accepted")
    except FMICallException as e:
        assert e.status == 3
    assert any("no-such-scene" in m for _, m in s.log), s.log
    s.fmu.freeInstance()


def test_vtk_frames_in_output_dir():
    out = tempfile.mkdtemp(prefix="karman-fmu-")
    try:
        s = Slave(output_dir=out, vtk_interval=0.02).initialize()
        for _ in range(4):
            s.step(0.01)
        s.close()
        files = sorted(p.name for p in Path(out).iterdir())
        assert "particles.pvd" in files, files
        assert len([f for f in files if f.endswith(".vtu")]) == 3, files
    finally:
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    import sys
    tests = [(n, f) for n, f in sorted(globals().items()) if n.startswith("test_") and callable(f)]
    failed = 0
    for name, f in tests:
        try:
            f()
            print(f"{name} ... ok")
        except Exception as e:  # noqa: BLE001
            failed += 1
            print(f"{name} ... FAILED: {e!r}")
    print(f"{len(tests) - failed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


def test_communication_steps_of_any_length_and_refused_inputs_change_nothing():
    """h = 0.5 (50 sub-steps), h = 1e-9 (one), and refused inputs that leave the state as it was:
    an instance that saw them and one that did not step on bitwise equal."""
    a, b = Slave(name="a").initialize(), Slave(name="b").initialize()
    for s in (a, b):
        s.set(inflow_u=1.0)
        s.step(0.5)
    fy_before = a.real("Fy")
    cd_before = a.real("Cd")
    for bad in [dict(inflow_u=float("nan")), dict(inflow_v=float("inf")),
                dict(frame_ay=float("-inf")), dict(inflow_u=-1.0)]:
        try:
            a.set(**bad)
            raise AssertionError(f"{bad} was accepted")
        except FMICallException:
            pass
    for h in [0.0, -0.5, float("nan")]:
        try:
            a.fmu.doStep(a.t, h)
            raise AssertionError(f"h = {h} was accepted")
        except FMICallException:
            pass
    assert a.real("Fy") == fy_before
    for s in (a, b):
        s.step(1e-9)
    # A step of 1e-9 reads the force of a full step (no 1/h pressure).
    assert abs(a.real("Cd") - cd_before) < 0.5 * abs(cd_before), (a.real("Cd"), cd_before)
    for s in (a, b):
        s.step(0.05)
    assert [a.real(n) for n in ("Fx", "Fy", "Cl", "probe_vorticity")] == \
        [b.real(n) for n in ("Fx", "Fy", "Cl", "probe_vorticity")]
    a.close()
    b.close()
