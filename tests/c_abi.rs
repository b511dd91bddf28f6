//! The C ABI (src/ffi.rs) called as C would call it, and the committed header checked against
//! a fresh cbindgen run.

use karman::ffi::*;
use std::ffi::{c_char, CStr, CString};
use std::ptr;

use KarmanStatus::*;

/// The tiny scene of the tests: ≈ 3,900 fluid particles.
const SMALL: [&str; 5] = [
    "domain.x_min=-3.0",
    "domain.x_max=5.0",
    "domain.y_min=-2.5",
    "domain.y_max=2.5",
    "probes=[{x=3.0, y=0.0}]",
];

fn last_error() -> String {
    unsafe { CStr::from_ptr(karman_last_error_message()) }
        .to_string_lossy()
        .into_owned()
}

fn small() -> *mut KarmanSimulation {
    let owned: Vec<CString> = SMALL.iter().map(|s| CString::new(*s).unwrap()).collect();
    let ptrs: Vec<*const c_char> = owned.iter().map(|s| s.as_ptr()).collect();
    let name = CString::new("re100-compact").unwrap();
    let mut sim = ptr::null_mut();
    let st =
        unsafe { karman_create_with_overrides(name.as_ptr(), ptrs.as_ptr(), ptrs.len(), &mut sim) };
    assert_eq!(st, KARMAN_OK, "{}", last_error());
    assert!(!sim.is_null());
    sim
}

fn time(sim: *mut KarmanSimulation) -> f64 {
    let mut t = f64::NAN;
    assert_eq!(unsafe { karman_get_time(sim, &mut t) }, KARMAN_OK);
    t
}

fn force(sim: *mut KarmanSimulation) -> (f64, f64, f64, f64) {
    let (mut fx, mut fy, mut cd, mut cl) = (0.0, 0.0, 0.0, 0.0);
    unsafe {
        assert_eq!(karman_get_force(sim, &mut fx, &mut fy), KARMAN_OK);
        assert_eq!(karman_get_coefficients(sim, &mut cd, &mut cl), KARMAN_OK);
    }
    (fx, fy, cd, cl)
}

#[test]
fn version_matches_the_crate() {
    let v = unsafe { CStr::from_ptr(karman_version()) }
        .to_str()
        .unwrap();
    assert_eq!(v, env!("CARGO_PKG_VERSION"));
    assert_eq!(
        KARMAN_VERSION_MAJOR.to_string(),
        env!("CARGO_PKG_VERSION_MAJOR")
    );
    assert_eq!(
        KARMAN_VERSION_MINOR.to_string(),
        env!("CARGO_PKG_VERSION_MINOR")
    );
}

#[test]
fn create_step_read_and_free() {
    let sim = small();
    unsafe {
        assert_eq!(karman_set_inflow(sim, 0.5, 0.0), KARMAN_OK);
        assert_eq!(karman_set_frame_acceleration(sim, 0.0, 0.1), KARMAN_OK);
        assert_eq!(karman_step(sim, 0.05), KARMAN_OK, "{}", last_error());
        assert_eq!(last_error(), "");
        assert!((time(sim) - 0.05).abs() < 1e-12);
        let (fx, fy, cd, cl) = force(sim);
        assert!(fx.is_finite() && fy.is_finite() && cd.is_finite() && cl.is_finite());
        let mut n = 0usize;
        assert_eq!(karman_get_particle_count(sim, &mut n), KARMAN_OK);
        assert!(n > 3000 && n < 5000, "{n} fluid particles");
        assert_eq!(karman_get_probe_count(sim, &mut n), KARMAN_OK);
        assert_eq!(n, 1);
        let mut p = KarmanProbeValues::default();
        assert_eq!(karman_get_probe(sim, 0, &mut p), KARMAN_OK);
        assert!(p.u.is_finite() && p.vorticity.is_finite());
        assert_eq!(karman_get_probe(sim, 1, &mut p), KARMAN_INVALID_ARGUMENT);
        assert!(last_error().contains("out of range"), "{}", last_error());
        karman_free(sim);
        karman_free(ptr::null_mut());
    }
}

#[test]
fn bad_arguments_are_rejected_and_change_nothing() {
    let sim = small();
    unsafe {
        assert_eq!(karman_step(sim, 0.02), KARMAN_OK);
        let before = force(sim);
        let t = time(sim);
        for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(karman_step(sim, dt), KARMAN_INVALID_ARGUMENT, "dt = {dt}");
            assert!(last_error().contains("dt"), "{}", last_error());
        }
        assert_eq!(
            karman_set_inflow(sim, f64::NAN, 0.0),
            KARMAN_INVALID_ARGUMENT
        );
        assert_eq!(karman_set_inflow(sim, -1.0, 0.0), KARMAN_INVALID_ARGUMENT);
        assert_eq!(karman_set_inflow(sim, 1e6, 0.0), KARMAN_INVALID_ARGUMENT);
        assert_eq!(
            karman_set_frame_acceleration(sim, 0.0, f64::INFINITY),
            KARMAN_INVALID_ARGUMENT
        );
        assert_eq!(karman_step(ptr::null_mut(), 0.01), KARMAN_NULL_POINTER);
        assert_eq!(
            karman_get_force(sim, ptr::null_mut(), ptr::null_mut()),
            KARMAN_NULL_POINTER
        );
        assert_eq!(
            karman_get_time(ptr::null(), ptr::null_mut()),
            KARMAN_NULL_POINTER
        );
        assert!(last_error().contains("NULL"));
        // One NULL among two outputs: the error names it, and the other is not written.
        let mut cd = -7.0;
        assert_eq!(
            karman_get_coefficients(sim, &mut cd, ptr::null_mut()),
            KARMAN_NULL_POINTER
        );
        assert_eq!(last_error(), "cl is NULL");
        assert_eq!(cd, -7.0);
        assert_eq!(time(sim), t);
        assert_eq!(force(sim), before);
        // Creating: bad scenes.
        let mut other = ptr::null_mut();
        let bad = CString::new("no-such-scene").unwrap();
        assert_eq!(karman_create(bad.as_ptr(), &mut other), KARMAN_SCENE_ERROR);
        assert!(other.is_null());
        let toml = CString::new("[fluid]\nre = -1.0\n").unwrap();
        assert_eq!(
            karman_create_from_toml(toml.as_ptr(), &mut other),
            KARMAN_SCENE_ERROR
        );
        assert!(!last_error().is_empty());
        let path = CString::new("/nonexistent/scene.toml").unwrap();
        assert_eq!(
            karman_create_from_file(path.as_ptr(), &mut other),
            KARMAN_SCENE_ERROR
        );
        assert_eq!(
            karman_create(ptr::null(), ptr::null_mut()),
            KARMAN_NULL_POINTER
        );
        let vtk = CString::new("/nonexistent/dir/frame.vtu").unwrap();
        assert_eq!(karman_write_vtk(sim, vtk.as_ptr()), KARMAN_IO_ERROR);
        karman_free(sim);
    }
}

#[test]
fn a_toml_text_may_start_from_a_built_in_scene() {
    // The small scene again, as a base and the values that differ from it.
    let text = "base = \"re100-compact\"\n[domain]\nx_min = -3.0\nx_max = 5.0\ny_min = -2.5\n\
                y_max = 2.5\n[[probes]]\nx = 3.0\ny = 0.0\n";
    let toml = CString::new(text).unwrap();
    unsafe {
        let mut sim = ptr::null_mut();
        let st = karman_create_from_toml(toml.as_ptr(), &mut sim);
        assert_eq!(st, KARMAN_OK, "{}", last_error());
        let reference = small();
        for s in [sim, reference] {
            assert_eq!(karman_step(s, 0.02), KARMAN_OK, "{}", last_error());
        }
        assert_eq!(force(sim), force(reference));
        karman_free(sim);
        karman_free(reference);
        // A base that is neither built in nor a file is a scene error that names it.
        let bad = CString::new("base = \"no-such-scene\"\n").unwrap();
        let mut other = ptr::null_mut();
        let st = karman_create_from_toml(bad.as_ptr(), &mut other);
        assert_eq!(st, KARMAN_SCENE_ERROR);
        assert!(other.is_null());
        assert!(last_error().contains("no-such-scene"), "{}", last_error());
    }
}

#[test]
fn an_unstable_step_restores_the_state() {
    let sim = small();
    unsafe {
        assert_eq!(karman_step(sim, 0.02), KARMAN_OK);
        let t = time(sim);
        let before = force(sim);
        let mut saved = ptr::null_mut();
        assert_eq!(karman_save_state(sim, &mut saved), KARMAN_OK);
        // A violent frame acceleration blows the flow up within a few sub-steps.
        assert_eq!(karman_set_frame_acceleration(sim, 0.0, 1e9), KARMAN_OK);
        let st = karman_step(sim, 0.2);
        assert_eq!(st, KARMAN_UNSTABLE, "{}", last_error());
        assert!(last_error().contains("restored"), "{}", last_error());
        assert_eq!(time(sim), t);
        assert_eq!(force(sim), before);
        karman_state_free(saved);
        karman_free(sim);
    }
}

#[test]
fn saved_states_replay_bitwise_also_through_bytes() {
    let sim = small();
    unsafe {
        assert_eq!(karman_set_inflow(sim, 1.0, 0.1), KARMAN_OK);
        assert_eq!(karman_step(sim, 0.03), KARMAN_OK);
        let mut state = ptr::null_mut();
        assert_eq!(karman_save_state(sim, &mut state), KARMAN_OK);
        assert_eq!(karman_step(sim, 0.04), KARMAN_OK);
        let first = force(sim);

        // Bytes: size query, too small, then right.
        let mut size = 0usize;
        assert_eq!(
            karman_state_serialize(state, ptr::null_mut(), 0, &mut size),
            KARMAN_OK
        );
        assert!(size > 1000);
        let mut small_buf = [0u8; 16];
        let mut needed = 0usize;
        assert_eq!(
            karman_state_serialize(state, small_buf.as_mut_ptr(), 16, &mut needed),
            KARMAN_BUFFER_TOO_SMALL
        );
        assert_eq!(needed, size);
        let mut buf = vec![0u8; size];
        assert_eq!(
            karman_state_serialize(state, buf.as_mut_ptr(), size, &mut size),
            KARMAN_OK
        );
        let mut copy = ptr::null_mut();
        assert_eq!(
            karman_state_deserialize(buf.as_ptr(), buf.len(), &mut copy),
            KARMAN_OK
        );
        assert_eq!(
            karman_state_deserialize(buf.as_ptr(), 10, &mut copy),
            KARMAN_INVALID_ARGUMENT
        );

        // Restore into the same instance and into a fresh one: both replay bitwise.
        assert_eq!(karman_restore_state(sim, state), KARMAN_OK);
        assert_eq!(karman_step(sim, 0.04), KARMAN_OK);
        assert_eq!(force(sim), first);
        let other = small();
        assert_eq!(karman_restore_state(other, copy), KARMAN_OK);
        assert_eq!(karman_step(other, 0.04), KARMAN_OK);
        assert_eq!(force(other), first);
        assert_eq!(time(other).to_bits(), time(sim).to_bits());

        assert_eq!(karman_restore_state(sim, ptr::null()), KARMAN_NULL_POINTER);
        karman_state_free(state);
        karman_state_free(copy);
        karman_state_free(ptr::null_mut());
        karman_free(sim);
        karman_free(other);
    }
}

#[test]
fn instances_run_on_different_threads() {
    let handles: Vec<_> = (0..2)
        .map(|i| {
            std::thread::spawn(move || {
                let sim = small();
                unsafe {
                    assert_eq!(karman_set_inflow(sim, 0.5 + i as f64, 0.0), KARMAN_OK);
                    assert_eq!(karman_step(sim, 0.02), KARMAN_OK);
                    // The message is per thread.
                    assert_eq!(karman_step(sim, -1.0), KARMAN_INVALID_ARGUMENT);
                    let message = last_error();
                    let (fx, _, _, _) = force(sim);
                    karman_free(sim);
                    (fx, message)
                }
            })
        })
        .collect();
    let results: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert!(results
        .iter()
        .all(|(fx, msg)| fx.is_finite() && msg.contains("dt")));
    assert_eq!(last_error(), "");
}

#[test]
fn writes_a_vtk_frame() {
    let sim = small();
    let dir = std::env::temp_dir().join(format!("karman-c-abi-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("frame.vtu");
    let c = CString::new(path.to_str().unwrap()).unwrap();
    unsafe {
        assert_eq!(
            karman_write_vtk(sim, c.as_ptr()),
            KARMAN_OK,
            "{}",
            last_error()
        );
        karman_free(sim);
    }
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("UnstructuredGrid"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The committed header is what cbindgen makes of src/ffi.rs now.
/// `KARMAN_BLESS=1 cargo test --release --test c_abi` rewrites it.
#[test]
fn header_is_up_to_date() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(root.join("cbindgen.toml")).unwrap();
    let mut fresh = Vec::new();
    cbindgen::Builder::new()
        .with_config(config)
        .with_src(root.join("src/ffi.rs"))
        .generate()
        .expect("cbindgen reads src/ffi.rs")
        .write(&mut fresh);
    let fresh = String::from_utf8(fresh).unwrap();
    let path = root.join("include/karman.h");
    if std::env::var_os("KARMAN_BLESS").is_some() {
        std::fs::write(&path, &fresh).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == fresh,
        "include/karman.h is out of date: run `KARMAN_BLESS=1 cargo test --release --test c_abi`"
    );
    for name in [
        "KARMAN_VERSION_MAJOR",
        "KARMAN_VERSION_MINOR",
        "karman_version",
        "KARMAN_OK",
    ] {
        assert!(fresh.contains(name), "{name} missing from the header");
    }
}
