//! Print the FMU's `modelDescription.xml` (from the same table as the value references), or
//! write it to the path given: `cargo run --release --no-default-features --features fmu
//! --example fmu_model_description -- OUT.xml` (`cargo xtask fmu` does this).

#[cfg(feature = "fmu")]
fn main() {
    let xml = karman::fmi2::variables::model_description();
    match std::env::args().nth(1) {
        Some(path) => std::fs::write(&path, xml).unwrap_or_else(|e| {
            eprintln!("cannot write {path}: {e}");
            std::process::exit(1)
        }),
        None => print!("{xml}"),
    }
}

#[cfg(not(feature = "fmu"))]
fn main() {
    eprintln!("build with --no-default-features --features fmu");
    std::process::exit(2);
}
