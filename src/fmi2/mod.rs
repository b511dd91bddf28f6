//! FMI 2.0 Co-Simulation: the 34 `fmi2*` functions of the FMU's shared library
//! (`binaries/linux64/karman.so`, built by `cargo xtask fmu` with `--features fmu`).
//!
//! State machine (as the Modelica Association's Reference-FMUs): `fmi2Instantiate` →
//! Instantiated → `fmi2EnterInitializationMode` → InitializationMode →
//! `fmi2ExitInitializationMode` (the simulation is built here from the parameters) → StepMode →
//! `fmi2Terminate` → Terminated; `fmi2Reset` returns to Instantiated from any state; a failure
//! that leaves the instance unusable moves it to Error, where only getters, `fmi2Reset` and
//! `fmi2FreeInstance` are allowed. Calls in a state that does not allow them return `fmi2Error`
//! with a logged reason and change nothing.
//!
//! An unstable `fmi2DoStep` returns `fmi2Discard` with a logged reason; the state is restored
//! to that at the start of the step, so outputs stay finite and the master may retry.

pub mod variables;

use crate::ffi::{check_state_fits, state_from_bytes, state_to_bytes};
use crate::output::vtk::VtkSeries;
use crate::{Scene, SimError, Simulation, State};
use serde::{Deserialize, Serialize};
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use variables::{vr, Causality, Type};

#[allow(non_camel_case_types)]
pub type fmi2Status = c_int;
pub const FMI2_OK: fmi2Status = 0;
pub const FMI2_WARNING: fmi2Status = 1;
pub const FMI2_DISCARD: fmi2Status = 2;
pub const FMI2_ERROR: fmi2Status = 3;

#[allow(non_camel_case_types)]
type fmi2Component = *mut c_void;
#[allow(non_camel_case_types)]
type fmi2FMUstate = *mut c_void;
#[allow(non_camel_case_types)]
type fmi2Boolean = c_int;
#[allow(non_camel_case_types)]
type fmi2Real = f64;
#[allow(non_camel_case_types)]
type fmi2Integer = c_int;
#[allow(non_camel_case_types)]
type fmi2String = *const c_char;
#[allow(non_camel_case_types)]
type fmi2ValueReference = c_uint;

const FMI2_COSIMULATION: c_int = 1;

/// Log categories of the model description.
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logEvents", "State changes and informational messages"),
    ("logStatusWarning", "Warnings"),
    ("logStatusDiscard", "Discarded steps (unstable flow)"),
    ("logStatusError", "Errors"),
    ("logAll", "Everything"),
];

type Logger =
    unsafe extern "C" fn(*mut c_void, fmi2String, fmi2Status, fmi2String, fmi2String, ...);

/// `fmi2CallbackFunctions` of the FMI 2.0 headers.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct CallbackFunctions {
    logger: Option<Logger>,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, fmi2Status)>,
    component_environment: *mut c_void,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Instantiated,
    Initialization,
    Step,
    Terminated,
    Error,
}

const INSTANTIATED: u8 = 1;
const INITIALIZATION: u8 = 2;
const STEP: u8 = 4;
const TERMINATED: u8 = 8;
const ERROR: u8 = 16;
const ANY: u8 = 31;

impl Mode {
    fn bit(self) -> u8 {
        match self {
            Mode::Instantiated => INSTANTIATED,
            Mode::Initialization => INITIALIZATION,
            Mode::Step => STEP,
            Mode::Terminated => TERMINATED,
            Mode::Error => ERROR,
        }
    }
}

/// The parameters as the importer set them. `re` and `d_small` are `None` until set: then the
/// scene's own `fluid.re` and `particles.spacing` are run, so that a scene chosen by name or
/// file runs as its file says (the start values 1000 and 0.1 are those of the default scene).
#[derive(Debug, Clone, PartialEq)]
struct Parameters {
    re: Option<f64>,
    d_small: Option<f64>,
    vtk_interval: f64,
    multiresolution: bool,
    scene: CString,
    output_dir: CString,
}

impl Default for Parameters {
    fn default() -> Self {
        Parameters {
            re: None,
            d_small: None,
            vtk_interval: 0.0,
            multiresolution: true,
            scene: CString::new(crate::scene::builtin::DEFAULT).unwrap(),
            output_dir: CString::default(),
        }
    }
}

/// What an FMU state holds besides the simulation's state.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct FmuState {
    sim: State,
    inputs: [f64; 4],
    next_vtk: f64,
}

struct Instance {
    name: CString,
    callbacks: CallbackFunctions,
    logging_on: bool,
    resources: Option<PathBuf>,
    mode: Mode,
    params: Parameters,
    /// inflow_u, inflow_v, frame_ax, frame_ay.
    inputs: [f64; 4],
    start_time: f64,
    sim: Option<Simulation>,
    vtk: Option<VtkSeries>,
    next_vtk: f64,
    /// Consecutive discarded steps: after two, fmi2GetBooleanStatus(fmi2Terminated) says true
    /// so that a master that retries the same step (fmpy) stops.
    discards: u32,
}

impl Instance {
    fn log(&self, status: fmi2Status, category: &str, message: &str) {
        let wanted = self.logging_on || status >= FMI2_WARNING;
        let Some(logger) = self.callbacks.logger else {
            return;
        };
        if !wanted {
            return;
        }
        let cat = CString::new(category).unwrap_or_default();
        // The message is a printf format (FMI 2.0 §2.1.5): escape '%', pass no arguments, so
        // that masters which do not format (ctypes loggers) read the text as it is.
        let msg = CString::new(message.replace('\0', " ").replace('%', "%%")).unwrap_or_default();
        // SAFETY: the master's logger, with a format string that takes no arguments.
        unsafe {
            logger(
                self.callbacks.component_environment,
                self.name.as_ptr(),
                status,
                cat.as_ptr(),
                msg.as_ptr(),
            )
        }
    }

    fn error(&self, message: &str) -> fmi2Status {
        self.log(FMI2_ERROR, "logStatusError", message);
        FMI2_ERROR
    }

    fn info(&self, message: &str) {
        self.log(FMI2_OK, "logEvents", message);
    }

    fn resolve_scene(&self) -> Result<Scene, String> {
        let name = self
            .params
            .scene
            .to_str()
            .map_err(|_| "scene is not UTF-8")?;
        if crate::scene::builtin::text(name).is_some() {
            return Scene::load(name).map_err(|e| e.to_string());
        }
        if let Some(dir) = &self.resources {
            let p = dir.join(name);
            if p.is_file() {
                return Scene::from_file(&p).map_err(|e| e.to_string());
            }
        }
        let p = Path::new(name);
        if p.is_absolute() && p.is_file() {
            return Scene::from_file(p).map_err(|e| e.to_string());
        }
        Err(format!(
            "scene `{name}` is neither a built-in scene ({}) nor a file in the FMU's resources ({})",
            crate::scene::builtin::NAMES.join(", "),
            self.resources
                .as_ref()
                .map_or("unknown".into(), |d| d.display().to_string())
        ))
    }

    /// Re or d_small as it is run: the built simulation's; before the build, the value set, or
    /// else the scene's own (the start value if the scene cannot be read yet).
    fn scene_value(&self, r: fmi2ValueReference) -> f64 {
        // The value set, the scene's field, and the model description's start value (the
        // default scene's, by a test), the fallback while the scene cannot be read.
        let (set, of): (Option<f64>, fn(&Scene) -> f64) = if r == vr::RE {
            (self.params.re, |s| s.fluid.re)
        } else {
            (self.params.d_small, |s| s.particles.spacing)
        };
        if let Some(sim) = &self.sim {
            return of(sim.scene());
        }
        set.or_else(|| self.resolve_scene().ok().as_ref().map(of))
            .or_else(|| variables::real_start(r))
            // Both have start values (`re_and_d_small_start_at_the_default_scenes_values`); a
            // panic here is caught at the FMI boundary and reported, never passed on as a value.
            .expect("Re and d_small have start values")
    }

    /// Build the simulation from the parameters and the inputs.
    fn build(&mut self) -> Result<(), String> {
        if self.sim.is_some() {
            return Ok(());
        }
        let mut scene = self.resolve_scene()?;
        if !self.params.multiresolution {
            // One resolution: the scene without its buffers, every particle of diameter d_small.
            scene.buffers.clear();
        }
        let overrides: Vec<String> = [
            self.params.re.map(|re| format!("fluid.re={re:?}")),
            self.params
                .d_small
                .map(|d| format!("particles.spacing={d:?}")),
        ]
        .into_iter()
        .flatten()
        .collect();
        let scene = scene
            .with_overrides(&overrides)
            .map_err(|e| e.to_string())?;
        let mut sim = Simulation::new(&scene).map_err(|e| e.to_string())?;
        if sim.scene().inflow.is_some() {
            sim.set_inflow(self.inputs[0], self.inputs[1])
                .map_err(|e| e.to_string())?;
        }
        sim.set_frame_acceleration(self.inputs[2], self.inputs[3])
            .map_err(|e| e.to_string())?;
        self.info(&format!(
            "scene `{}` built: {} fluid particles, Re = {}, spacing = {}, {}",
            scene.name,
            sim.fluid_count(),
            scene.fluid.re,
            scene.particles.spacing,
            match (scene.buffers.len(), self.params.multiresolution) {
                (0, true) => "one resolution (the scene has no buffers)".to_string(),
                (0, false) => "one resolution (multiresolution = false)".to_string(),
                (n, _) => format!("{} resolutions joined by {n} buffer(s)", n + 1),
            }
        ));
        self.sim = Some(sim);
        Ok(())
    }

    fn time(&self) -> f64 {
        self.start_time + self.sim.as_ref().map_or(0.0, |s| s.time())
    }

    fn write_vtk_if_due(&mut self, force: bool) -> Result<(), String> {
        let (Some(series), Some(sim)) = (self.vtk.as_mut(), self.sim.as_ref()) else {
            return Ok(());
        };
        let interval = self.params.vtk_interval;
        let t = sim.time();
        if force || interval <= 0.0 || t >= self.next_vtk - 1e-9 * interval.max(1.0) {
            series
                .write(
                    sim.particles(),
                    sim.hydrostatic_pressure(),
                    self.start_time + t,
                )
                .map_err(|e| format!("cannot write a VTK frame: {e}"))?;
            if interval > 0.0 {
                while self.next_vtk <= t + 1e-9 * interval.max(1.0) {
                    self.next_vtk += interval;
                }
            }
        }
        Ok(())
    }

    fn apply_inputs(&mut self, new: [f64; 4]) -> Result<(), String> {
        for (i, x) in new.iter().enumerate() {
            if !x.is_finite() {
                return Err(format!("{} = {x} is not finite", INPUT_NAMES[i]));
            }
        }
        if new[0] < 0.0 {
            return Err(format!(
                "inflow_u = {} < 0: reversed inflow is not supported",
                new[0]
            ));
        }
        if let Some(sim) = self.sim.as_mut() {
            if new[0] != self.inputs[0] || new[1] != self.inputs[1] {
                if sim.scene().inflow.is_none() {
                    return Err(
                        "this scene has no inflow boundary: inflow_u/inflow_v cannot be set".into(),
                    );
                }
                sim.set_inflow(new[0], new[1]).map_err(|e| e.to_string())?;
            }
            sim.set_frame_acceleration(new[2], new[3])
                .map_err(|e| e.to_string())?;
        }
        self.inputs = new;
        Ok(())
    }

    fn output_real(&self, r: u32) -> f64 {
        let Some(sim) = self.sim.as_ref() else {
            return 0.0;
        };
        let f = sim.force();
        let x = match r {
            vr::FX => f.fx,
            vr::FY => f.fy,
            vr::CD => f.cd,
            vr::CL => f.cl,
            vr::PROBE_VORTICITY => sim.probes().first().map_or(0.0, |p| p.vorticity),
            _ => 0.0,
        };
        if x.is_finite() {
            x
        } else {
            0.0
        }
    }
}

const INPUT_NAMES: [&str; 4] = ["inflow_u", "inflow_v", "frame_ax", "frame_ay"];

// ---- call plumbing ------------------------------------------------------------------------------

/// Run `f` on the instance if its mode allows `allowed`; no panic escapes.
unsafe fn call(
    c: fmi2Component,
    function: &str,
    allowed: u8,
    f: impl FnOnce(&mut Instance) -> fmi2Status,
) -> fmi2Status {
    if c.is_null() {
        return FMI2_ERROR;
    }
    // SAFETY: the master passes the component made by fmi2Instantiate.
    let inst = unsafe { &mut *(c as *mut Instance) };
    if inst.mode.bit() & allowed == 0 {
        return inst.error(&format!(
            "{function}: illegal call sequence (the instance is in {:?} mode)",
            inst.mode
        ));
    }
    match catch_unwind(AssertUnwindSafe(|| f(inst))) {
        Ok(status) => status,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            inst.mode = Mode::Error;
            inst.error(&format!("{function}: internal error (panic): {what}"))
        }
    }
}

unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the master promises n readable elements.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the master promises n writable elements.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

const GET: u8 = INITIALIZATION | STEP | TERMINATED | ERROR;
const SET: u8 = INSTANTIATED | INITIALIZATION | STEP;

fn uri_to_path(uri: &str) -> Option<PathBuf> {
    let rest = uri
        .strip_prefix("file://localhost")
        .or_else(|| uri.strip_prefix("file://"))
        .or_else(|| uri.strip_prefix("file:"))?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let Ok(b) = u8::from_str_radix(std::str::from_utf8(&bytes[i + 1..i + 3]).ok()?, 16) {
                out.push(b);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    Some(PathBuf::from(String::from_utf8(out).ok()?))
}

// ---- inquiry, logging, lifetime --------------------------------------------------------------------

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// `c` from fmi2Instantiate; `categories` holds `n` strings.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetDebugLogging", ANY, |inst| {
            let Some(cats) = slice(categories, n) else {
                return inst.error("fmi2SetDebugLogging: categories is NULL");
            };
            for &cat in cats {
                if cat.is_null() {
                    return inst.error("fmi2SetDebugLogging: a category is NULL");
                }
                let name = CStr::from_ptr(cat).to_string_lossy();
                if !LOG_CATEGORIES.iter().any(|(c, _)| *c == name) {
                    return inst.error(&format!("fmi2SetDebugLogging: unknown category `{name}`"));
                }
            }
            inst.logging_on = logging_on != 0;
            FMI2_OK
        })
    }
}

/// # Safety
/// Strings are NUL-terminated; `functions` points to the master's callbacks.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: fmi2String,
    fmu_type: c_int,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let made = catch_unwind(AssertUnwindSafe(|| unsafe {
        let callbacks = functions.as_ref().copied()?;
        let name = if instance_name.is_null() {
            CString::new("karman").unwrap()
        } else {
            CStr::from_ptr(instance_name).to_owned()
        };
        let resources = if resource_location.is_null() {
            None
        } else {
            uri_to_path(&CStr::from_ptr(resource_location).to_string_lossy())
        };
        let inst = Box::new(Instance {
            name,
            callbacks,
            logging_on: logging_on != 0,
            resources,
            mode: Mode::Instantiated,
            params: Parameters::default(),
            inputs: [1.0, 0.0, 0.0, 0.0],
            start_time: 0.0,
            sim: None,
            vtk: None,
            next_vtk: 0.0,
            discards: 0,
        });
        if fmu_type != FMI2_COSIMULATION {
            inst.error("fmi2Instantiate: karman is a Co-Simulation FMU (fmi2CoSimulation only)");
            return None;
        }
        let g = if guid.is_null() {
            String::new()
        } else {
            CStr::from_ptr(guid).to_string_lossy().into_owned()
        };
        if g != variables::GUID {
            inst.error(&format!(
                "fmi2Instantiate: GUID {g} does not match this FMU's {}",
                variables::GUID
            ));
            return None;
        }
        inst.info(&format!(
            "instantiated (karman {}), resources at {:?}",
            env!("CARGO_PKG_VERSION"),
            inst.resources
        ));
        Some(Box::into_raw(inst) as fmi2Component)
    }));
    match made {
        Ok(Some(c)) => c,
        _ => std::ptr::null_mut(),
    }
}

/// # Safety
/// `c` from fmi2Instantiate, not yet freed.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if !c.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: made by Box::into_raw in fmi2Instantiate.
            drop(unsafe { Box::from_raw(c as *mut Instance) })
        }));
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    _stop_time_defined: fmi2Boolean,
    _stop_time: fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetupExperiment", INSTANTIATED, |inst| {
            if !start_time.is_finite() {
                return inst.error("fmi2SetupExperiment: startTime is not finite");
            }
            inst.start_time = start_time;
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(c, "fmi2EnterInitializationMode", INSTANTIATED, |inst| {
            inst.mode = Mode::Initialization;
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(c, "fmi2ExitInitializationMode", INITIALIZATION, |inst| {
            if let Err(e) = inst.build() {
                inst.mode = Mode::Error;
                return inst.error(&format!("fmi2ExitInitializationMode: {e}"));
            }
            let dir = inst.params.output_dir.to_string_lossy().into_owned();
            if !dir.is_empty() {
                match VtkSeries::new(Path::new(&dir)) {
                    Ok(series) => inst.vtk = Some(series),
                    Err(e) => {
                        inst.mode = Mode::Error;
                        return inst.error(&format!(
                            "fmi2ExitInitializationMode: cannot use output_dir {dir}: {e}"
                        ));
                    }
                }
                inst.next_vtk = 0.0;
                if let Err(e) = inst.write_vtk_if_due(true) {
                    inst.mode = Mode::Error;
                    return inst.error(&e);
                }
            }
            inst.mode = Mode::Step;
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(c, "fmi2Terminate", STEP, |inst| {
            inst.mode = Mode::Terminated;
            inst.info("terminated");
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(c, "fmi2Reset", ANY, |inst| {
            inst.mode = Mode::Instantiated;
            inst.params = Parameters::default();
            inst.inputs = [1.0, 0.0, 0.0, 0.0];
            inst.start_time = 0.0;
            inst.sim = None;
            inst.vtk = None;
            inst.next_vtk = 0.0;
            inst.discards = 0;
            FMI2_OK
        })
    }
}

// ---- getters and setters -----------------------------------------------------------------------------

fn unknown(inst: &Instance, function: &str, r: u32) -> fmi2Status {
    inst.error(&format!("{function}: unknown value reference {r}"))
}

/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vrs: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetReal", GET, |inst| {
            let (Some(vrs), Some(out)) = (slice(vrs, n), slice_mut(value, n)) else {
                return inst.error("fmi2GetReal: NULL array");
            };
            if inst.mode == Mode::Initialization {
                if let Err(e) = inst.build() {
                    return inst.error(&format!("fmi2GetReal: {e}"));
                }
            }
            for (r, o) in vrs.iter().zip(out.iter_mut()) {
                *o = match *r {
                    vr::INFLOW_U => inst.inputs[0],
                    vr::INFLOW_V => inst.inputs[1],
                    vr::FRAME_AX => inst.inputs[2],
                    vr::FRAME_AY => inst.inputs[3],
                    vr::FX | vr::FY | vr::CD | vr::CL | vr::PROBE_VORTICITY => inst.output_real(*r),
                    vr::RE => inst.scene_value(vr::RE),
                    vr::D_SMALL => inst.scene_value(vr::D_SMALL),
                    vr::VTK_INTERVAL => inst.params.vtk_interval,
                    _ => return unknown(inst, "fmi2GetReal", *r),
                };
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vrs: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetInteger", GET, |inst| {
            let (Some(vrs), Some(out)) = (slice(vrs, n), slice_mut(value, n)) else {
                return inst.error("fmi2GetInteger: NULL array");
            };
            if inst.mode == Mode::Initialization {
                if let Err(e) = inst.build() {
                    return inst.error(&format!("fmi2GetInteger: {e}"));
                }
            }
            for (r, o) in vrs.iter().zip(out.iter_mut()) {
                *o = match *r {
                    vr::PARTICLE_COUNT => inst
                        .sim
                        .as_ref()
                        .map_or(0, |s| s.fluid_count().min(i32::MAX as usize) as i32),
                    _ => return unknown(inst, "fmi2GetInteger", *r),
                };
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vrs: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetBoolean", GET, |inst| {
            let (Some(vrs), Some(out)) = (slice(vrs, n), slice_mut(value, n)) else {
                return inst.error("fmi2GetBoolean: NULL array");
            };
            for (r, o) in vrs.iter().zip(out.iter_mut()) {
                *o = match *r {
                    vr::MULTIRESOLUTION => inst.params.multiresolution as fmi2Boolean,
                    _ => return unknown(inst, "fmi2GetBoolean", *r),
                };
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `n` elements. The strings stay valid until
/// the parameter is set again or the instance is freed.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vrs: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetString", GET, |inst| {
            let (Some(vrs), Some(out)) = (slice(vrs, n), slice_mut(value, n)) else {
                return inst.error("fmi2GetString: NULL array");
            };
            for (r, o) in vrs.iter().zip(out.iter_mut()) {
                *o = match *r {
                    vr::SCENE => inst.params.scene.as_ptr(),
                    vr::OUTPUT_DIR => inst.params.output_dir.as_ptr(),
                    _ => return unknown(inst, "fmi2GetString", *r),
                };
            }
            FMI2_OK
        })
    }
}

/// Parameters can be set before the simulation is built (instantiated and initialization mode).
fn check_parameter(inst: &mut Instance, function: &str, name: &str) -> Result<(), fmi2Status> {
    match inst.mode {
        Mode::Instantiated | Mode::Initialization => {
            // A parameter set in initialization mode after an output was read: rebuild.
            inst.sim = None;
            Ok(())
        }
        _ => Err(inst.error(&format!(
            "{function}: {name} is a fixed parameter: it can only be set before fmi2ExitInitializationMode"
        ))),
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vrs: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2SetReal";
    unsafe {
        call(c, F, SET, |inst| {
            let (Some(vrs), Some(vals)) = (slice(vrs, n), slice(value, n)) else {
                return inst.error("fmi2SetReal: NULL array");
            };
            let mut inputs = inst.inputs;
            let mut inputs_changed = false;
            for (&r, &x) in vrs.iter().zip(vals) {
                let Some(var) = variables::find(Type::Real, r) else {
                    return unknown(inst, F, r);
                };
                match var.causality {
                    Causality::Output => {
                        return inst.error(&format!("{F}: {} is an output", var.name))
                    }
                    Causality::Input => {
                        inputs[r as usize] = x;
                        inputs_changed = true;
                    }
                    Causality::Parameter => {
                        if let Err(s) = check_parameter(inst, F, var.name) {
                            return s;
                        }
                        let ok = match r {
                            vr::RE | vr::D_SMALL => x.is_finite() && x > 0.0,
                            _ => x.is_finite() && x >= 0.0,
                        };
                        if !ok {
                            return inst.error(&format!(
                                "{F}: {} = {x} is out of range (finite and {} 0)",
                                var.name,
                                if r == vr::VTK_INTERVAL { ">=" } else { ">" }
                            ));
                        }
                        match r {
                            vr::RE => inst.params.re = Some(x),
                            vr::D_SMALL => inst.params.d_small = Some(x),
                            _ => inst.params.vtk_interval = x,
                        }
                    }
                }
            }
            if inputs_changed {
                if let Err(e) = inst.apply_inputs(inputs) {
                    return inst.error(&format!("{F}: {e} (inputs unchanged)"));
                }
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vrs: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetInteger", SET, |inst| {
            let Some(vrs) = slice(vrs, n) else {
                return inst.error("fmi2SetInteger: NULL array");
            };
            let _ = value;
            match vrs.first() {
                None => FMI2_OK,
                Some(&r) if r == vr::PARTICLE_COUNT => {
                    inst.error("fmi2SetInteger: particle_count is an output")
                }
                Some(&r) => unknown(inst, "fmi2SetInteger", r),
            }
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vrs: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2SetBoolean";
    unsafe {
        call(c, F, SET, |inst| {
            let (Some(vrs), Some(vals)) = (slice(vrs, n), slice(value, n)) else {
                return inst.error("fmi2SetBoolean: NULL array");
            };
            for (&r, &x) in vrs.iter().zip(vals) {
                if r != vr::MULTIRESOLUTION {
                    return unknown(inst, F, r);
                }
                if let Err(s) = check_parameter(inst, F, "multiresolution") {
                    return s;
                }
                inst.params.multiresolution = x != 0;
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `n` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vrs: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetString";
    unsafe {
        call(c, F, SET, |inst| {
            let (Some(vrs), Some(vals)) = (slice(vrs, n), slice(value, n)) else {
                return inst.error("fmi2SetString: NULL array");
            };
            for (&r, &x) in vrs.iter().zip(vals) {
                let Some(var) = variables::find(Type::String, r) else {
                    return unknown(inst, F, r);
                };
                if let Err(s) = check_parameter(inst, F, var.name) {
                    return s;
                }
                if x.is_null() {
                    return inst.error(&format!("{F}: {} is NULL", var.name));
                }
                let s = CStr::from_ptr(x).to_owned();
                match r {
                    vr::SCENE => inst.params.scene = s,
                    _ => inst.params.output_dir = s,
                }
            }
            FMI2_OK
        })
    }
}

// ---- FMU states ------------------------------------------------------------------------------------

/// The instance's state (a step depends on the state alone, so a restored run replays bitwise).
fn snapshot(inst: &mut Instance) -> Result<FmuState, String> {
    let sim = inst
        .sim
        .as_ref()
        .ok_or("no simulation yet (call it after fmi2ExitInitializationMode)")?;
    let state = sim.save_state();
    Ok(FmuState {
        sim: state,
        inputs: inst.inputs,
        next_vtk: inst.next_vtk,
    })
}

/// # Safety
/// `c` from fmi2Instantiate; `state` writable (NULL or a state of this instance to overwrite).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetFMUstate", GET, |inst| {
            if state.is_null() {
                return inst.error("fmi2GetFMUstate: FMUstate is NULL");
            }
            let snap = match snapshot(inst) {
                Ok(snap) => snap,
                Err(e) => return inst.error(&format!("fmi2GetFMUstate: {e}")),
            };
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(snap)) as fmi2FMUstate;
            } else {
                *((*state) as *mut FmuState) = snap;
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `state` from fmi2GetFMUstate or fmi2DeSerializeFMUstate.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetFMUstate", GET, |inst| {
            let Some(st) = (state as *const FmuState).as_ref() else {
                return inst.error("fmi2SetFMUstate: FMUstate is NULL");
            };
            let Some(sim) = inst.sim.as_mut() else {
                return inst.error(
                    "fmi2SetFMUstate: no simulation yet (call it after fmi2ExitInitializationMode)",
                );
            };
            if let Err(e) = check_state_fits(sim, &st.sim) {
                return inst.error(&format!("fmi2SetFMUstate: {e}"));
            }
            sim.restore_state(&st.sim);
            inst.inputs = st.inputs;
            inst.next_vtk = st.next_vtk;
            inst.discards = 0;
            if inst.mode == Mode::Error || inst.mode == Mode::Terminated {
                inst.mode = Mode::Step;
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `state` points to NULL or a state not yet freed.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2FreeFMUstate", ANY, |_| {
            if !state.is_null() && !(*state).is_null() {
                drop(Box::from_raw((*state) as *mut FmuState));
                *state = std::ptr::null_mut();
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `state` a live state; `size` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SerializedFMUstateSize", ANY, |inst| {
            let Some(st) = (state as *const FmuState).as_ref() else {
                return inst.error("fmi2SerializedFMUstateSize: FMUstate is NULL");
            };
            if size.is_null() {
                return inst.error("fmi2SerializedFMUstateSize: size is NULL");
            }
            *size = state_to_bytes(st).len();
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `state` a live state; `bytes` writable for `size` bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut c_char,
    size: usize,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SerializeFMUstate", ANY, |inst| {
            let Some(st) = (state as *const FmuState).as_ref() else {
                return inst.error("fmi2SerializeFMUstate: FMUstate is NULL");
            };
            let data = state_to_bytes(st);
            if bytes.is_null() || size < data.len() {
                return inst.error(&format!(
                    "fmi2SerializeFMUstate: the buffer ({size} bytes) is smaller than the state ({} bytes)",
                    data.len()
                ));
            }
            std::ptr::copy_nonoverlapping(data.as_ptr(), bytes as *mut u8, data.len());
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `bytes` readable for `size` bytes; `state` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    bytes: *const c_char,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2DeSerializeFMUstate", ANY, |inst| {
            if bytes.is_null() || state.is_null() {
                return inst.error("fmi2DeSerializeFMUstate: NULL argument");
            }
            let data = std::slice::from_raw_parts(bytes as *const u8, size);
            let st: FmuState = match state_from_bytes(data) {
                Ok(s) => s,
                Err(e) => return inst.error(&format!("fmi2DeSerializeFMUstate: {e}")),
            };
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(st)) as fmi2FMUstate;
            } else {
                *((*state) as *mut FmuState) = st;
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _unknown: *const fmi2ValueReference,
    _n_unknown: usize,
    _known: *const fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const fmi2Real,
    _dv_unknown: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetDirectionalDerivative", ANY, |inst| {
            inst.error("fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false)")
        })
    }
}

// ---- co-simulation -----------------------------------------------------------------------------------

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2SetRealInputDerivatives", ANY, |inst| {
            inst.error("fmi2SetRealInputDerivatives: inputs are not interpolated (canInterpolateInputs = false)")
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _n: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetRealOutputDerivatives", ANY, |inst| {
            inst.error("fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)")
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    current: fmi2Real,
    h: fmi2Real,
    _no_set_prior: fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2DoStep";
    unsafe {
        call(c, F, STEP, |inst| {
            if !h.is_finite() || h <= 0.0 {
                return inst.error(&format!(
                    "{F}: communicationStepSize = {h} must be finite and > 0"
                ));
            }
            let t = inst.time();
            if !current.is_finite() || (current - t).abs() > 1e-6 * t.abs().max(1.0) {
                return inst.error(&format!(
                    "{F}: currentCommunicationPoint = {current} but the FMU is at t = {t}"
                ));
            }
            let sim = inst.sim.as_mut().expect("step mode has a simulation");
            let saved = sim.save_state();
            let result = catch_unwind(AssertUnwindSafe(|| sim.advance(h)));
            match result {
                Ok(Ok(_)) => {}
                Ok(Err(e)) => {
                    sim.restore_state(&saved);
                    let discard = matches!(e, SimError::Unstable { .. });
                    let msg = format!(
                        "{F} from t = {current} by {h}: {e}; the state is restored to t = {current}"
                    );
                    return if discard {
                        inst.discards += 1;
                        inst.log(FMI2_DISCARD, "logStatusDiscard", &msg);
                        FMI2_DISCARD
                    } else {
                        inst.error(&msg)
                    };
                }
                Err(payload) => {
                    sim.restore_state(&saved);
                    std::panic::resume_unwind(payload);
                }
            }
            inst.discards = 0;
            if let Err(e) = inst.write_vtk_if_due(false) {
                inst.log(FMI2_WARNING, "logStatusWarning", &format!("{F}: {e}"));
                return FMI2_WARNING;
            }
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    unsafe {
        call(c, "fmi2CancelStep", ANY, |inst| {
            inst.error(
                "fmi2CancelStep: steps are never asynchronous (canRunAsynchronuously = false)",
            )
        })
    }
}

const LAST_SUCCESSFUL_TIME: c_int = 2;
const TERMINATED_KIND: c_int = 3;

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2Status,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetStatus", ANY, |inst| {
            inst.error("fmi2GetStatus: only defined after fmi2DoStep returned fmi2Pending, which this FMU never does")
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `value` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetRealStatus", ANY, |inst| {
            if kind != LAST_SUCCESSFUL_TIME || value.is_null() {
                return inst.error("fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
            }
            *value = inst.time();
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetIntegerStatus", ANY, |inst| {
            inst.error("fmi2GetIntegerStatus: no integer status")
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate; `value` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    kind: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetBooleanStatus", ANY, |inst| {
            if kind != TERMINATED_KIND || value.is_null() {
                return inst.error("fmi2GetBooleanStatus: only fmi2Terminated is available");
            }
            // After a discarded step the master may retry (smaller step, other inputs); a
            // second discard in a row asks it to stop.
            *value = (inst.discards >= 2) as fmi2Boolean;
            FMI2_OK
        })
    }
}

/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    _kind: c_int,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        call(c, "fmi2GetStringStatus", ANY, |inst| {
            inst.error("fmi2GetStringStatus: no string status")
        })
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn resource_uris_become_paths() {
        assert_eq!(
            super::uri_to_path("file:///tmp/a%20b/resources").unwrap(),
            std::path::PathBuf::from("/tmp/a b/resources")
        );
        assert_eq!(
            super::uri_to_path("file:/tmp/x").unwrap(),
            std::path::PathBuf::from("/tmp/x")
        );
    }
}
