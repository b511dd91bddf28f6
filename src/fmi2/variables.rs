//! The FMU's variables: one table gives the value references the code uses and the
//! `modelDescription.xml` that `cargo xtask fmu` packs, so the two cannot disagree.

/// Value references (per type, as FMI 2.0 allows).
pub mod vr {
    // Real
    pub const INFLOW_U: u32 = 0;
    pub const INFLOW_V: u32 = 1;
    pub const FRAME_AX: u32 = 2;
    pub const FRAME_AY: u32 = 3;
    pub const FX: u32 = 4;
    pub const FY: u32 = 5;
    pub const CD: u32 = 6;
    pub const CL: u32 = 7;
    pub const PROBE_VORTICITY: u32 = 8;
    pub const RE: u32 = 9;
    pub const D_SMALL: u32 = 10;
    pub const VTK_INTERVAL: u32 = 11;
    // Integer
    pub const PARTICLE_COUNT: u32 = 0;
    // Boolean
    pub const MULTIRESOLUTION: u32 = 0;
    // String
    pub const SCENE: u32 = 0;
    pub const OUTPUT_DIR: u32 = 1;
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    Real,
    Integer,
    Boolean,
    String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    Parameter,
}

/// One scalar variable of the model description.
#[derive(Debug, Clone, Copy)]
pub struct Variable {
    pub name: &'static str,
    pub ty: Type,
    pub vr: u32,
    pub causality: Causality,
    /// Start value as written in the XML (inputs and parameters).
    pub start: Option<&'static str>,
    pub description: &'static str,
}

const fn v(
    name: &'static str,
    ty: Type,
    vr: u32,
    causality: Causality,
    start: Option<&'static str>,
    description: &'static str,
) -> Variable {
    Variable {
        name,
        ty,
        vr,
        causality,
        start,
        description,
    }
}

use Causality::*;
use Type::*;

/// The start value of the Real variable `vr` as the model description writes it (`None` for
/// outputs and for variables of other types).
pub fn real_start(vr: u32) -> Option<f64> {
    VARIABLES
        .iter()
        .find(|v| v.vr == vr && matches!(v.ty, Real))
        .and_then(|v| v.start)
        .and_then(|s| s.parse().ok())
}

/// All variables, in the order of the model description (index = position + 1).
pub const VARIABLES: &[Variable] = &[
    v("inflow_u", Real, vr::INFLOW_U, Input, Some("1.0"),
      "Inflow velocity x component [m/s], >= 0 (the scene's start-up ramp still applies)"),
    v("inflow_v", Real, vr::INFLOW_V, Input, Some("0.0"),
      "Inflow velocity y component [m/s]"),
    v("frame_ax", Real, vr::FRAME_AX, Input, Some("0.0"),
      "Acceleration of the cylinder's frame, x [m/s2]; the fluid feels -frame_ax"),
    v("frame_ay", Real, vr::FRAME_AY, Input, Some("0.0"),
      "Acceleration of the cylinder's frame, y [m/s2]; the fluid feels -frame_ay"),
    v("Fx", Real, vr::FX, Output, None, "Force on the cylinder, x (drag) [N/m]"),
    v("Fy", Real, vr::FY, Output, None, "Force on the cylinder, y (lift) [N/m]"),
    v("Cd", Real, vr::CD, Output, None, "Drag coefficient Fx / (0.5 rho U^2 D) [1]"),
    v("Cl", Real, vr::CL, Output, None, "Lift coefficient Fy / (0.5 rho U^2 D) [1]"),
    v("probe_vorticity", Real, vr::PROBE_VORTICITY, Output, None,
      "Vorticity at the scene's first probe [1/s] (0 without probes)"),
    v("Re", Real, vr::RE, Parameter, Some("1000.0"),
      "Reynolds number U D / nu; when set, overrides the scene's fluid.re, else the scene's own is run (start: the default scene's)"),
    v("d_small", Real, vr::D_SMALL, Parameter, Some("0.1"),
      "Particle spacing of the finest resolution [m]; when set, overrides particles.spacing, else the scene's own is run (start: the default scene's)"),
    v("vtk_interval", Real, vr::VTK_INTERVAL, Parameter, Some("0.0"),
      "Simulated time between VTK frames in output_dir [s]; 0 = every communication point"),
    v("particle_count", Integer, vr::PARTICLE_COUNT, Output, None,
      "Number of fluid particles"),
    v("multiresolution", Boolean, vr::MULTIRESOLUTION, Parameter, Some("true"),
      "true: the scene's buffers split and merge particles between resolutions; false: the buffers are dropped and every particle has diameter d_small"),
    v("scene", String, vr::SCENE, Parameter, Some(crate::scene::builtin::DEFAULT),
      "Built-in scene name (seed, seed-single, re100, ...) or a .toml file in the FMU's resources/ (small.toml) or an absolute path"),
    v("output_dir", String, vr::OUTPUT_DIR, Parameter, Some(""),
      "Directory for VTK frames (particles.pvd + .vtu); empty = no files"),
];

/// Identifies this model description; fmi2Instantiate checks it.
/// Change it whenever the variables change.
pub const GUID: &str = "{5f0c2a3e-9b61-4d7a-8e21-3c4d5e6f0002}";

fn escape(s: &str) -> std::string::String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The `modelDescription.xml` of the FMU.
pub fn model_description() -> std::string::String {
    use std::fmt::Write;
    let mut x = std::string::String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"karman\" guid=\"{GUID}\" \
         description=\"2D incompressible SPH flow around a cylinder (karman {ver})\" \
         generationTool=\"karman {ver}\" variableNamingConvention=\"flat\" numberOfEventIndicators=\"0\">",
        ver = env!("CARGO_PKG_VERSION")
    );
    x.push_str(
        "  <CoSimulation modelIdentifier=\"karman\" needsExecutionTool=\"false\" \
         canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" \
         maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" \
         canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" \
         providesDirectionalDerivative=\"false\"/>\n",
    );
    x.push_str("  <LogCategories>\n");
    for (name, d) in super::LOG_CATEGORIES {
        let _ = writeln!(
            x,
            "    <Category name=\"{name}\" description=\"{}\"/>",
            escape(d)
        );
    }
    x.push_str("  </LogCategories>\n");
    x.push_str("  <DefaultExperiment startTime=\"0.0\" stopTime=\"10.0\" stepSize=\"0.01\"/>\n");
    x.push_str("  <ModelVariables>\n");
    for (i, var) in VARIABLES.iter().enumerate() {
        let (causality, variability) = match (var.causality, var.ty) {
            (Input, _) => ("input", "continuous"),
            (Output, Real) => ("output", "continuous"),
            (Output, _) => ("output", "discrete"),
            (Parameter, _) => ("parameter", "fixed"),
        };
        let _ = writeln!(
            x,
            "    <!-- index {} -->\n    <ScalarVariable name=\"{}\" valueReference=\"{}\" causality=\"{causality}\" \
             variability=\"{variability}\"{} description=\"{}\">",
            i + 1,
            var.name,
            var.vr,
            if var.causality == Parameter { " initial=\"exact\"" } else { "" },
            escape(var.description)
        );
        let ty = match var.ty {
            Real => "Real",
            Integer => "Integer",
            Boolean => "Boolean",
            String => "String",
        };
        match var.start {
            Some(s) => {
                let _ = writeln!(x, "      <{ty} start=\"{}\"/>", escape(s));
            }
            None => {
                let _ = writeln!(x, "      <{ty}/>");
            }
        }
        x.push_str("    </ScalarVariable>\n");
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    let outputs: Vec<usize> = VARIABLES
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Output)
        .map(|(i, _)| i + 1)
        .collect();
    for i in &outputs {
        let _ = writeln!(x, "      <Unknown index=\"{i}\"/>");
    }
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &outputs {
        let _ = writeln!(x, "      <Unknown index=\"{i}\"/>");
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

/// The variable of a type and value reference.
pub fn find(ty: Type, vr: u32) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.ty == ty && v.vr == vr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_are_unique_per_type() {
        for (i, a) in VARIABLES.iter().enumerate() {
            for b in &VARIABLES[i + 1..] {
                assert!(!(a.ty == b.ty && a.vr == b.vr), "{} and {}", a.name, b.name);
                assert_ne!(a.name, b.name);
            }
        }
    }

    #[test]
    fn inputs_and_parameters_have_start_values() {
        for v in VARIABLES {
            assert_eq!(v.start.is_some(), v.causality != Output, "{}", v.name);
        }
    }

    /// Re and d_small start at the default scene's values, as their descriptions say; the
    /// instance falls back on these while its scene cannot be read.
    #[test]
    fn re_and_d_small_start_at_the_default_scenes_values() {
        let scene = crate::Scene::load(crate::scene::builtin::DEFAULT).unwrap();
        assert_eq!(real_start(vr::RE), Some(scene.fluid.re));
        assert_eq!(real_start(vr::D_SMALL), Some(scene.particles.spacing));
        assert_eq!(real_start(vr::FX), None);
    }
}
