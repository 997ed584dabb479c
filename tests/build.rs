//! Sets `cfg(qemu_missing)` when `qemu-system-arm` cannot be started and `CI` is not set
//! (`qemu_probe::set_qemu_missing_cfg`, shared with firmware/qemu/build.rs).

fn main() {
    qemu_probe::set_qemu_missing_cfg();
}
