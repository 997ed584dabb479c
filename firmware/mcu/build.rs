//! Picks the board's `memory.x` and the linker scripts.
use std::{env, fs, path::PathBuf};

fn main() {
    let qemu = env::var_os("CARGO_FEATURE_QEMU").is_some();
    let nucleo = env::var_os("CARGO_FEATURE_NUCLEO_F446RE").is_some();
    let memory = match (qemu, nucleo) {
        (true, false) => "memory/qemu.x",
        (false, true) => "memory/nucleo-f446re.x",
        _ => panic!(
            "enable exactly one board feature: `qemu` (default) or \
             `--no-default-features --features nucleo-f446re`"
        ),
    };
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    fs::copy(memory, out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed={memory}");
    println!("cargo:rerun-if-changed=build.rs");
    // Only the binary links; `link.x` (cortex-m-rt) includes memory.x.
    println!("cargo:rustc-link-arg-bins=--nmagic");
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    if nucleo {
        println!("cargo:rustc-link-arg-bins=-Tdefmt.x");
    }
    if qemu {
        // cortex-m-rt's `device` feature makes link.x include a device.x (a PAC's list of
        // interrupt handler aliases). The QEMU board has no PAC: its `__INTERRUPTS` points every
        // IRQ at DefaultHandler, so the list is empty.
        fs::write(
            out.join("device.x"),
            "/* mps2-an386: every IRQ is DefaultHandler (src/board/qemu.rs) */\n",
        )
        .expect("write device.x");
    }
}
