//! Built-in scenes, kept as commented TOML so that `karman scene NAME` prints what is run.

/// Names of the built-in scenes; the first is the default main job.
pub const NAMES: &[&str] = &[
    "seed",
    "seed-single",
    "seed-4-levels",
    "re100",
    "re100-compact",
    "re100-unconfined",
    "taylor-green",
    "poiseuille",
];

/// The default scene (the seed's case).
pub const DEFAULT: &str = "seed";

/// TOML text of a built-in scene.
pub fn text(name: &str) -> Option<&'static str> {
    Some(match name {
        "seed" => SEED,
        "seed-single" => SEED_SINGLE,
        "seed-4-levels" => SEED_4_LEVELS,
        "re100" => RE100,
        "re100-compact" => RE100_COMPACT,
        "re100-unconfined" => RE100_UNCONFINED,
        "taylor-green" => TAYLOR_GREEN,
        "poiseuille" => POISEUILLE,
        _ => return None,
    })
}

/// Everything the seed's cases share: the scene below the name, without regions, with the
/// particle diameter of the finest level (a string literal).
macro_rules! seed_case {
    ($spacing:literal) => {
        concat!(
            r#"
[fluid]
re = 1000.0

[domain]
x_min = -10.0
x_max = 20.0
y_min = -5.0
y_max = 5.0
x_boundary = "inflow-outflow"
y_boundary = "periodic"

[particles]
spacing = "#,
            $spacing,
            r#"
h_factor = 1.3

[cylinder]
center = [0.0, 0.0]
diameter = 1.0
wall_layers = 3

[inflow]
u = 1.0
v = 0.0
profile = "uniform"
ramp_time = 1.0          # smooth start from rest over one convective time

[initial]
velocity = "rest"

[time]
dt_max = 0.01
t_end = 100.0
cfl = 0.25

[solver]
iterations = 10          # the seed's fixed K
shifting = 2.0

[[probes]]
x = 10.0
y = 0.0

[output]
vtk_interval = 2.0
snapshots = [50.0]
vorticity_range = 5.0

[analysis]
start = 40.0             # St, mean Cd and Cl amplitude from t = 40 on
"#
        )
    };
}

const SEED: &str = concat!(
    r#"# The seed's case (Izawa et al., section 2.3) with two resolutions: particles of
# diameter 0.1 near the cylinder, 0.1 * sqrt(2) outside, joined by a buffer 1 D wide whose
# rectangle has corners rounded with radius 1 and in which particles split and merge. The
# fine region is x in [-2, 6], y in [-2, 2] (2 D upstream, 6 D of wake, 2 D to each side);
# the buffer's outer outline is x in [-3, 7], y in [-3, 3]. Otherwise exactly `seed-single`:
# Re = 1000, dt = 0.01, a 30 x 10 domain periodic in y, the probe at (10, 0).
name = "seed"
"#,
    seed_case!("0.1"),
    r#"
[[buffers]]
x_min = -3.0
x_max = 7.0
y_min = -3.0
y_max = 3.0
width = 1.0              # l
corner_radius = 1.0
"#
);

const SEED_SINGLE: &str = concat!(
    r#"# The seed's case (Izawa et al., section 2.3) with fine particles only:
# a cylinder of diameter 1 in a uniform stream, Re = 1000, particles of diameter 0.1,
# dt = 0.01, inflow/outflow in x, periodic in y, a 30 x 10 domain (300 D^2, about 29,900
# fluid particles), the vorticity probe at (10, 0).
name = "seed-single"
"#,
    seed_case!("0.1")
);

const SEED_4_LEVELS: &str = concat!(
    r#"# The seed's case with four levels: particles of diameter 0.05 near the cylinder (20 per
# diameter), then 0.0707, 0.1 and 0.1414 outside, joined by three nested buffers 0.7 D wide
# with corners rounded with radius 1 (innermost first; each buffer's outline is given, its
# finer side lies 0.7 inside). The finest region is x in [-1.8, 5.3], y in [-1.3, 1.3]: the
# boundary layer, the separation and the first 5 D of the wake. About 37,800 fluid particles;
# the advective limit on the finest particles sets dt at about 0.009. Otherwise exactly
# `seed`: Re = 1000, a 30 x 10 domain periodic in y, the probe at (10, 0).
name = "seed-4-levels"
"#,
    seed_case!("0.05"),
    r#"
[[buffers]]
x_min = -2.5
x_max = 6.0
y_min = -2.0
y_max = 2.0
width = 0.7
corner_radius = 1.0

[[buffers]]
x_min = -4.0
x_max = 9.0
y_min = -3.2
y_max = 3.2
width = 0.7
corner_radius = 1.0

[[buffers]]
x_min = -6.5
x_max = 12.0
y_min = -4.5
y_max = 4.5
width = 0.7
corner_radius = 1.0
"#
);

/// Everything the Re = 100 cases share: the scene below the name, without regions, with the
/// domain's extent, the end time, the snapshot time and the analysis window's start (string
/// literals).
macro_rules! re100_case {
    (
        x: [$x_min:literal, $x_max:literal],
        y: [$y_min:literal, $y_max:literal],
        spacing: $spacing:literal,
        t_end: $t_end:literal,
        snapshot: $snapshot:literal,
        analysis_start: $analysis_start:literal,
        solver: $solver:literal $(,)?
    ) => {
        concat!(
            r#"
[fluid]
re = 100.0

[domain]
x_min = "#,
            $x_min,
            r#"
x_max = "#,
            $x_max,
            r#"
y_min = "#,
            $y_min,
            r#"
y_max = "#,
            $y_max,
            r#"
x_boundary = "inflow-outflow"
y_boundary = "periodic"

[particles]
spacing = "#,
            $spacing,
            r#"
h_factor = 1.3

[cylinder]
center = [0.0, 0.0]
diameter = 1.0
wall_layers = 3

[inflow]
u = 1.0
ramp_time = 1.0

# A cross-stream pulse (v = 0.2 sin^2, t = 5 to 7) breaks the wake's symmetry: the street is
# developed by t = 35 instead of whenever round-off grows into it (t = 55 to 90 without it).
[inflow.kick]
v = 0.2
start = 5.0
duration = 2.0

[initial]
velocity = "rest"

[time]
dt_max = 0.01
t_end = "#,
            $t_end,
            r#"
cfl = 0.25

[solver]
iterations = 10
shifting = 2.0
"#,
            $solver,
            r#"
[[probes]]
x = 10.0
y = 0.0

[output]
vtk_interval = 5.0
snapshots = ["#,
            $snapshot,
            r#"]
vorticity_range = 3.0

[analysis]
start = "#,
            $analysis_start,
            r#"
"#
        )
    };
}

/// The 50 x 32 D Re = 100 case (blockage 1/32) to t = 120, figures over [80, 120], at the
/// given spacing near the cylinder and with the given `[solver]` lines (a string literal).
macro_rules! re100_unconfined_case {
    (spacing: $spacing:literal, solver: $solver:literal $(,)?) => {
        re100_case!(
            x: ["-20.0", "30.0"],
            y: ["-16.0", "16.0"],
            spacing: $spacing,
            t_end: "120.0",
            snapshot: "100.0",
            analysis_start: "80.0",
            solver: $solver,
        )
    };
}

/// The three buffers of the 50 x 32 D Re = 100 domain that take 10 particles per diameter
/// out to 0.2828 (a string literal).
macro_rules! re100_far_buffers {
    () => {
        r#"
[[buffers]]
x_min = -3.0
x_max = 7.0
y_min = -3.0
y_max = 3.0
width = 1.0
corner_radius = 1.0

[[buffers]]
x_min = -6.0
x_max = 12.0
y_min = -5.0
y_max = 5.0
width = 1.0
corner_radius = 1.0

[[buffers]]
x_min = -10.0
x_max = 20.0
y_min = -8.0
y_max = 8.0
width = 1.0
corner_radius = 1.0
"#
    };
}

const RE100: &str = concat!(
    r#"# Cylinder at Re = 100 for validation against the published St = 0.164-0.167, mean
# Cd = 1.32-1.35 and Cl amplitude 0.32-0.34 (unconfined), with a lift clean enough to drive a
# structure every step. 50 x 32 D (blockage 1/32), inflow 20 D upstream, outflow 30 D
# downstream, periodic in y. Particles of diameter 0.05 (20 per diameter) in x in [-0.7, 4.0],
# y in [-0.7, 0.7], then 0.0707, 0.1, 0.1414, 0.2 and 0.2828 outwards through five nested
# buffers (the inner two 0.3 and 0.5 D wide with corners rounded with radius 0.5, the outer
# three those of `re100-unconfined`); about 37,400 fluid particles. Figures over t in
# [80, 120]; see docs/validation.md ("The built-in re100"). `re100-compact` is the cheap
# 24 x 12 D single-resolution case, `re100-unconfined` this domain at 10 per diameter.
name = "re100"
"#,
    re100_unconfined_case!(
        spacing: "0.05",
        solver: r#"# The density error is removed by moving the particles, not by accelerating the fluid:
# the pressure and the force are the divergence-free flow's. Costs about 14 % more work a step.
density_correction = "positions"
"#,
    ),
    r#"
[[buffers]]
x_min = -1.0
x_max = 4.3
y_min = -1.0
y_max = 1.0
width = 0.3
corner_radius = 0.5

[[buffers]]
x_min = -1.7
x_max = 5.0
y_min = -1.7
y_max = 1.7
width = 0.5
corner_radius = 0.5
"#,
    re100_far_buffers!()
);

const RE100_COMPACT: &str = concat!(
    r#"# Cylinder at Re = 100 in a compact domain, single resolution: the quick case, and the base
# of the tests and the noise studies. Domain height 12 D (blockage 1/12), 10 particles per
# diameter, inflow 6 D upstream, outflow 18 D downstream, periodic in y; about 28,700
# particles. The domain raises mean Cd by about half of its +16 % over the published 1.33
# (measured 1.41-1.44 with 24 D height and the inflow 12 D upstream: --set domain.y_min=-12
# --set domain.y_max=12 --set domain.x_min=-12, with --t-end 100 --set analysis.start=60).
# `re100` is the validation case. See docs/validation.md.
name = "re100-compact"
"#,
    re100_case!(
        x: ["-6.0", "18.0"],
        y: ["-6.0", "6.0"],
        spacing: "0.1",
        t_end: "80.0",
        snapshot: "50.0",
        analysis_start: "40.0",
        solver: "",
    )
);

const RE100_UNCONFINED: &str = concat!(
    r#"# Cylinder at Re = 100 in a domain of low blockage, made affordable by nested buffers:
# 50 x 32 D (blockage 1/32), inflow 20 D upstream, outflow 30 D downstream, periodic in y.
# Particles of diameter 0.1 (10 per diameter) near the cylinder, then 0.1414, 0.2 and 0.2828
# outwards; the three buffers' outer outlines are x in [-3, 7] x [-3, 3], [-6, 12] x [-5, 5]
# and [-10, 20] x [-8, 8], each 1 D wide with corners rounded with radius 1. About 33,300
# particles, where the fine particles alone would take 160,000. The kick reaches the cylinder
# after the 20 D from the inflow, so the street is developed by t = 70 (not 35 as in
# `re100-compact`): the figures are taken over t in [80, 120]. See docs/validation.md.
name = "re100-unconfined"
"#,
    re100_unconfined_case!(spacing: "0.1", solver: ""),
    re100_far_buffers!()
);

const TAYLOR_GREEN: &str = r#"# Taylor-Green vortex on the periodic unit square, Re = 100:
# u = -e^{bt} cos(2 pi x) sin(2 pi y), v = e^{bt} sin(2 pi x) cos(2 pi y), b = -8 pi^2 / Re;
# the kinetic energy decays as e^{2bt}. No cylinder, no inflow, no probes.
name = "taylor-green"

[fluid]
re = 100.0

[domain]
x_min = 0.0
x_max = 1.0
y_min = 0.0
y_max = 1.0
x_boundary = "periodic"
y_boundary = "periodic"

[particles]
spacing = 0.02
h_factor = 1.3

[initial]
velocity = "taylor-green"

[time]
dt_max = 0.005
t_end = 0.5

[output]
vtk_interval = 0.1
vorticity_range = 10.0
"#;

const POISEUILLE: &str = r#"# Plane Poiseuille flow: a channel of width 1 between no-slip walls, periodic in x, driven by
# the body force g = 8 nu U / L^2 so that the steady centreline velocity is U = 1 (Re = 10
# on the centreline velocity and the width). Steady profile u(y) = 4 U y (1 - y).
name = "poiseuille"
body_force = [0.8, 0.0]

[fluid]
re = 10.0

[domain]
x_min = 0.0
x_max = 1.0
y_min = 0.0
y_max = 1.0
x_boundary = "periodic"
y_boundary = "walls"

[particles]
spacing = 0.05
h_factor = 1.3

[time]
dt_max = 0.01
t_end = 5.0

[output]
vtk_interval = 0.5
vorticity_range = 4.0
"#;
