//! Project tasks (`cargo xtask <task>`), following the cargo-xtask convention.
//!
//! * `cargo xtask test` — everything CI runs: the Rust test suite (unit, behaviour and CLI
//!   tests) in release mode, then a short end-to-end run of the command-line tool.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

fn main() -> ExitCode {
    let task = std::env::args().nth(1).unwrap_or_default();
    let result = match task.as_str() {
        "test" => test(),
        _ => {
            eprintln!("usage: cargo xtask test");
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
    run(cargo().args(["build", "--release", "--workspace"]))?;
    run(cargo().args(["test", "--release", "--workspace"]))?;
    // End to end: the default main job's scene, briefly, through the installed binary.
    let out = root().join("target").join("xtask-smoke");
    let _ = std::fs::remove_dir_all(&out);
    run(Command::new(root().join("target/release/karman"))
        .args(["run", "seed-single", "--t-end", "0.2", "--quiet", "--out"])
        .arg(&out))?;
    for f in [
        "forces.csv",
        "probes.csv",
        "summary.json",
        "vtk/particles.pvd",
    ] {
        if !out.join(f).exists() {
            return Err(format!("the smoke run wrote no {f}"));
        }
    }
    eprintln!("xtask: all tests passed");
    Ok(())
}
