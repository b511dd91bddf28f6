//! Project tasks (`cargo xtask <task>`), following the cargo-xtask convention.
//!
//! * `cargo xtask test` — everything CI runs: the Rust test suite (unit, behaviour, CLI and C ABI
//!   tests) in release mode, a short end-to-end run of the command-line tool, then the
//!   co-simulation component: the FMU, the C and C++ examples, and the Python (fmpy) tests.
//! * `cargo xtask fmu` — build the FMI 2.0 Co-Simulation FMU `target/fmu/karman.fmu`.
//! * `cargo xtask cosim-test` — only the co-simulation part of `test` (FMU, C, C++, Python).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

fn main() -> ExitCode {
    let task = std::env::args().nth(1).unwrap_or_default();
    let result = match task.as_str() {
        "test" => test(),
        "fmu" => fmu().map(|_| ()),
        "cosim-test" => cosimulation_tests(),
        _ => {
            eprintln!("usage: cargo xtask test|fmu|cosim-test");
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

fn run(cmd: &mut Command) -> Result<(), String> {
    eprintln!("xtask: running {cmd:?}");
    let status = cmd
        .current_dir(root())
        .status()
        .map_err(|e| format!("cannot start {cmd:?}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{cmd:?} failed with {status}"))
    }
}

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

fn test() -> Result<(), String> {
    ensure_libclang()?;
    // All targets at once: a plain build leaves out the dev-dependencies, whose features then
    // rebuild serde, syn and their kin a second time for the tests (time and disk in CI).
    run(cargo().args(["build", "--release", "--workspace", "--all-targets"]))?;
    run(cargo().args(["test", "--release", "--workspace"]))?;
    // The FMI glue's own unit tests (the variable table, resource URIs) build only with the
    // `fmu` feature, which the default features leave out.
    run(cargo().args(["test", "--release", "--lib", "--features", "fmu", "fmi2::"]))?;
    // End to end: the seed's two scenes, briefly, through the installed binary.
    let smoke = root().join("target").join("xtask-smoke");
    let _ = std::fs::remove_dir_all(&smoke);
    for scene in ["seed", "seed-single"] {
        let out = smoke.join(scene);
        run(Command::new(root().join("target/release/karman"))
            .args(["run", scene, "--t-end", "0.3", "--quiet"])
            .args(["--set", "output.vtk_interval=0.1", "--out"])
            .arg(&out))?;
        for f in [
            "forces.csv",
            "probes.csv",
            "summary.json",
            "scene.toml",
            "vtk/particles.pvd",
        ] {
            if !out.join(f).exists() {
                return Err(format!("the smoke run of {scene} wrote no {f}"));
            }
        }
    }
    // The stability suite's command line (its cases are tests/stability.rs), on two cases.
    let stability = smoke.join("stability");
    run(Command::new(root().join("target/release/karman"))
        .args(["study", "stability", "--quick", "--case", "inflow-reversal"])
        .args(["--case", "non-finite-inputs", "--out"])
        .arg(&stability))?;
    for f in ["stability.csv", "stability.md"] {
        if !stability.join(f).exists() {
            return Err(format!("karman study stability wrote no {f}"));
        }
    }
    cosimulation_tests()?;
    // The multi-resolution comparison of docs/multiresolution.md, on the smoke runs' frames
    // (the Python environment is the one the co-simulation tests made).
    run(Command::new(root().join("target/venv/bin/python"))
        .arg("examples/python/compare_resolutions.py")
        .arg("--multi")
        .arg(smoke.join("seed"))
        .arg("--single")
        .arg(smoke.join("seed-single"))
        .args(["--time", "0.3", "--window-start", "0.1", "--out"])
        .arg(smoke.join("compare")))?;
    eprintln!("xtask: all tests passed");
    Ok(())
}

// ---- co-simulation component ------------------------------------------------------------------

/// Build `target/fmu/karman.fmu`: the library without the CLI dependencies and with the fmi2
/// entry points, its model description (generated from the Rust variable table) and resources.
fn fmu() -> Result<PathBuf, String> {
    let root = root();
    let features = ["--no-default-features", "--features", "fmu"];
    run(cargo().args(["build", "--release", "--lib"]).args(features))?;
    let out = root.join("target/fmu");
    let staging = out.join("staging");
    let _ = std::fs::remove_dir_all(&staging);
    let bin_dir = staging.join("binaries/linux64");
    std::fs::create_dir_all(&bin_dir).map_err(|e| format!("{}: {e}", bin_dir.display()))?;
    let so = bin_dir.join("karman.so");
    std::fs::copy(root.join("target/release/libkarman.so"), &so)
        .map_err(|e| format!("cannot copy libkarman.so: {e}"))?;
    // Another build of the default features may have replaced the library meanwhile.
    let bytes = std::fs::read(&so).map_err(|e| e.to_string())?;
    if !bytes.windows(10).any(|w| w == b"fmi2DoStep") {
        return Err(
            "target/release/libkarman.so has no fmi2DoStep: it was rebuilt without \
                    the fmu feature meanwhile; run `cargo xtask fmu` again"
                .into(),
        );
    }
    // Debug line tables stay in target/release; the FMU ships the code only (21 MB → 4 MB).
    run(Command::new("strip").arg("--strip-debug").arg(&so))?;
    let xml = staging.join("modelDescription.xml");
    run(cargo()
        .args(["run", "--quiet", "--release"])
        .args(features)
        .args(["--example", "fmu_model_description", "--"])
        .arg(&xml))?;
    let fmu = out.join("karman.fmu");
    let mut files = vec![
        ("modelDescription.xml".to_string(), xml),
        ("binaries/linux64/karman.so".to_string(), so),
    ];
    let resources = root.join("fmu/resources");
    let mut names: Vec<_> = std::fs::read_dir(&resources)
        .map_err(|e| format!("{}: {e}", resources.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for name in names {
        files.push((format!("resources/{name}"), resources.join(&name)));
    }
    let doc = root.join("docs/cosimulation.md");
    if doc.exists() {
        files.push(("documentation/cosimulation.md".into(), doc));
    }
    write_zip(&fmu, &files)?;
    eprintln!("xtask: wrote {}", fmu.display());
    Ok(fmu)
}

fn write_zip(path: &Path, files: &[(String, PathBuf)]) -> Result<(), String> {
    let tmp = path.with_extension("fmu.tmp");
    let file = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    for (name, src) in files {
        let data = std::fs::read(src).map_err(|e| format!("{}: {e}", src.display()))?;
        zip.start_file(name.as_str(), options)
            .map_err(|e| format!("zip {name}: {e}"))?;
        zip.write_all(&data)
            .map_err(|e| format!("zip {name}: {e}"))?;
    }
    zip.finish().map_err(|e| format!("zip: {e}"))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// The FMU, the C and C++ examples against the C ABI, and the Python tests of the FMU.
fn cosimulation_tests() -> Result<(), String> {
    let root = root();
    let fmu = fmu()?;
    // target/release/libkarman.{so,a} are now those of the fmu build: the C ABI is in both.
    let lib = root.join("target/release");
    let build = root.join("target/examples-c");
    std::fs::create_dir_all(&build).map_err(|e| e.to_string())?;
    let scene = root.join("fmu/resources/small.toml");
    // C99 against the shared library.
    let c_exe = build.join("karman_c_example");
    run(Command::new("gcc")
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-O2",
        ])
        .arg("-I")
        .arg(root.join("include"))
        .arg(root.join("examples/c/main.c"))
        .arg("-o")
        .arg(&c_exe)
        .arg("-L")
        .arg(&lib)
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .args(["-lkarman", "-lm"]))?;
    run(Command::new(&c_exe).arg(&scene))?;
    // C++17 against the static library.
    let cpp_exe = build.join("karman_cpp_example");
    run(Command::new("g++")
        .args(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-O2"])
        .arg("-I")
        .arg(root.join("include"))
        .arg("-I")
        .arg(root.join("examples/cpp"))
        .arg(root.join("examples/cpp/main.cpp"))
        .arg("-o")
        .arg(&cpp_exe)
        .arg(lib.join("libkarman.a"))
        .args(["-lpthread", "-ldl", "-lm"]))?;
    run(Command::new(&cpp_exe).arg(&scene))?;
    // The same examples through CMake, as a C/C++ project would build them.
    ensure_cmake()?;
    let cmake_build = root.join("target/examples-cmake");
    run(Command::new("cmake")
        .arg("-S")
        .arg(root.join("examples"))
        .arg("-B")
        .arg(&cmake_build))?;
    run(Command::new("cmake").arg("--build").arg(&cmake_build))?;
    run(Command::new("ctest")
        .arg("--test-dir")
        .arg(&cmake_build)
        .arg("--output-on-failure"))?;
    // Python: fmpy's validation and the tests of the FMU.
    let venv = root.join("target/venv");
    let python = venv.join("bin/python");
    if !python.exists() {
        run(Command::new("python3").args(["-m", "venv"]).arg(&venv))?;
    }
    run(Command::new(&python).args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "--disable-pip-version-check",
        "fmpy==0.3.32",
        "numpy",
        "pytest",
        "meshio",
        "matplotlib",
        "dask[distributed]",
    ]))?;
    run(Command::new(venv.join("bin/fmpy"))
        .arg("validate")
        .arg(&fmu))?;
    run(Command::new(&python)
        .args(["-m", "pytest", "-q", "tests/python"])
        .env("KARMAN_FMU", &fmu)
        .env("KARMAN_BIN", root.join("target/release/karman")))?;
    run(Command::new(&python)
        .arg("examples/python/spring_cylinder.py")
        .arg("--fmu")
        .arg(&fmu)
        .args(["--t-end", "0.3", "--out"])
        .arg(build.join("spring_cylinder.png")))?;
    // Rust host: the FMU imported by the `fmi` crate, then the overhead benchmark, briefly.
    ensure_libclang()?;
    let host = |command: &str, extra: &[&str]| {
        run(cargo()
            .args([
                "run",
                "--quiet",
                "--release",
                "-p",
                "karman-fmu-host",
                "--",
                command,
            ])
            .arg(&fmu)
            .args(extra))
    };
    host("check", &[])?;
    host("bench", &["--steps", "5"])?;
    Ok(())
}

/// cmake is not on every machine image: install it with apt-get (CI runs as root) if missing.
/// The `fmi` crate (the Rust importer of the FMU host, `fmu/host`) generates its bindings with
/// bindgen, which needs libclang: install it with apt-get if it is missing.
fn ensure_libclang() -> Result<(), String> {
    let present = std::env::var_os("LIBCLANG_PATH").is_some()
        || std::fs::read_dir("/usr/lib")
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with("llvm-"))
            .any(|e| {
                e.path().join("lib/libclang.so").exists()
                    || e.path().join("lib/libclang.so.1").exists()
            });
    if present {
        return Ok(());
    }
    eprintln!("xtask: libclang not found (the fmi crate's bindgen needs it)");
    apt_install(&["--no-install-recommends", "libclang-dev"])
}

fn ensure_cmake() -> Result<(), String> {
    let present = Command::new("cmake")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if present {
        return Ok(());
    }
    eprintln!("xtask: cmake not found");
    apt_install(&["cmake"])
}

/// Install Debian packages (CI runs as root), after refreshing the package lists.
fn apt_install(packages: &[&str]) -> Result<(), String> {
    eprintln!("xtask: installing {} with apt-get", packages.join(" "));
    run(Command::new("apt-get").args(["update", "-qq"]))?;
    run(Command::new("apt-get")
        .args(["install", "-y", "-qq"])
        .args(packages))
}
