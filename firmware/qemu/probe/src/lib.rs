//! The build scripts of qemu-link (`firmware/qemu/build.rs`) and system-tests
//! (`tests/build.rs`): one call to [`set_qemu_missing_cfg`].

use std::env;
use std::process::{Command, Stdio};

/// Sets `cfg(qemu_missing)` when `qemu-system-arm` cannot be started and `CI` is not set, so
/// that the tests that boot the firmware under QEMU show as ignored, not as passed. Under `CI`
/// the cfg is never set: the tests run, and fail without QEMU (`qemu_link::firmware_for_test`).
/// Call it from a build script: it prints the build script's instructions to stdout.
pub fn set_qemu_missing_cfg() {
    println!("cargo:rustc-check-cfg=cfg(qemu_missing)");
    println!("cargo:rerun-if-env-changed=CI");
    let qemu = "qemu-system-arm";
    let started = Command::new(qemu)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    // Check again when QEMU is installed or removed; not on every change of PATH, which would
    // rebuild qemu-link's dependents (hil-sim, host) for nothing. `cargo clean -p qemu-link`
    // (or `-p system-tests`) forces a new check.
    let path = env::var_os("PATH").unwrap_or_default();
    let dirs: Vec<_> = env::split_paths(&path).collect();
    match dirs.iter().map(|d| d.join(qemu)).find(|f| f.is_file()) {
        Some(binary) => println!("cargo:rerun-if-changed={}", binary.display()),
        None => dirs
            .iter()
            .filter(|d| d.is_dir())
            .for_each(|d| println!("cargo:rerun-if-changed={}", d.display())),
    }
    if !started && env::var_os("CI").is_none() {
        println!("cargo:rustc-cfg=qemu_missing");
    }
}
