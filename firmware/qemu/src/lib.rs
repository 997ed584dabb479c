//! The firmware under QEMU as a byte stream: boot `firmware/mcu`'s image on QEMU's
//! `mps2-an386` and talk to its UART0 like to any serial port.
//!
//! ```no_run
//! use std::io::{Read, Write};
//! let elf = qemu_link::build_firmware()?;
//! let mut link = qemu_link::QemuLink::boot(&elf)?;
//! link.write_all(&[0x00])?; // frames from `protocol`, e.g. through embedded_io_adapters::std::FromStd
//! # Ok::<(), std::io::Error>(())
//! ```
//!
//! QEMU runs as `qemu-system-arm -M mps2-an386 -nographic -monitor none -serial pty
//! -semihosting-config enable=on,target=native -icount shift=0 -kernel ELF`:
//!
//! - the UART is a pseudo-terminal; QEMU names it on stdout ("char device redirected to
//!   /dev/pts/N"), [`QemuLink::boot`] opens it raw;
//! - the firmware's semihosting output (logs, the stack high-water mark, panics) arrives on
//!   QEMU's stdout too and is kept line by line in [`QemuLink::console`];
//! - `-icount shift=0` ties the emulated clock to the instruction count, so the firmware's
//!   SysTick cost figures repeat exactly from boot to boot.
//!
//! Dropping the link kills QEMU.

use std::fs::{File, OpenOptions};
use std::io::{self, BufRead, BufReader, Read, Write};
use std::os::fd::AsFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::Duration;

use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
use nix::sys::termios::{cfmakeraw, tcgetattr, tcsetattr, SetArg};

/// The QEMU executable.
pub const QEMU: &str = "qemu-system-arm";
/// How long [`QemuLink::boot`] waits for QEMU to name its pty.
pub const BOOT_TIMEOUT: Duration = Duration::from_secs(10);
/// The read timeout a new link starts with.
pub const DEFAULT_READ_TIMEOUT: Duration = Duration::from_secs(10);

/// Emulated instructions per count of the firmware's cost clock (`Telemetry.cost`, SysTick at
/// the 25 MHz core clock) under `-icount shift=0`, one instruction per nanosecond; measured by
/// `firmware/mcu/src/bin/calibrate.rs` and checked by this crate's tests.
pub const INSTRUCTIONS_PER_COST_COUNT: u64 = 40;

/// Where the firmware reads its team key record on `mps2-an386` (just past the image's 64 KiB;
/// firmware/mcu/memory/qemu.x, `KEYREC`). [`QemuLink::boot_keyed`] puts a record there with
/// QEMU's generic loader (`-device loader,file=REC,addr=0x10000`).
pub const KEY_RECORD_ADDR: u32 = 0x0001_0000;

/// QEMU's arguments before the ELF path.
pub fn qemu_args() -> [&'static str; 12] {
    [
        "-M",
        "mps2-an386",
        "-nographic",
        "-monitor",
        "none",
        "-serial",
        "pty",
        "-semihosting-config",
        "enable=on,target=native",
        "-icount",
        "shift=0",
        "-kernel",
    ]
}

/// Whether `qemu-system-arm` can be started.
pub fn qemu_available() -> bool {
    Command::new(QEMU)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// The firmware image for a test, built once per test process. Where `qemu-system-arm` is
/// missing the tests are normally ignored already (build.rs sets `cfg(qemu_missing)` for
/// `#[cfg_attr(qemu_missing, ignore = …)]`); run anyway (`--include-ignored`) it prints
/// `SKIPPED: …` (`what` names the test) straight to the process's stderr, past the harness's
/// capture, and returns `None`. Under `CI` it panics instead, since CI installs QEMU and a skip
/// there would hide a regression.
pub fn firmware_for_test(what: &str) -> Option<PathBuf> {
    static ELF: std::sync::OnceLock<Option<PathBuf>> = std::sync::OnceLock::new();
    ELF.get_or_init(|| {
        if !qemu_available() {
            if std::env::var_os("CI").is_some() {
                panic!("qemu-system-arm is missing and CI is set: install it (.ci/run does)");
            }
            let _ = writeln!(
                io::stderr(),
                "SKIPPED: qemu-system-arm not found; install it (apt-get install qemu-system-arm) to run {what}"
            );
            return None;
        }
        Some(build_firmware().expect("firmware build"))
    })
    .clone()
}

/// `firmware/mcu`, the firmware crate.
pub fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../mcu")
}

/// Names a prebuilt QEMU image for [`build_firmware`] to return instead of building one.
pub const FIRMWARE_ELF_VAR: &str = "VIGIL_FIRMWARE_ELF";

/// The QEMU image's path: `$VIGIL_FIRMWARE_ELF` if set (a prebuilt image; it must exist),
/// else `cargo build --release` in `firmware/mcu` (default board) and the ELF it produced.
/// Cargo makes the build a no-op when the image is up to date.
pub fn build_firmware() -> io::Result<PathBuf> {
    if let Some(elf) = std::env::var_os(FIRMWARE_ELF_VAR) {
        let elf = PathBuf::from(elf);
        return if elf.is_file() {
            Ok(elf)
        } else {
            Err(io::Error::new(
                io::ErrorKind::NotFound,
                format!("{FIRMWARE_ELF_VAR}={} is not a file", elf.display()),
            ))
        };
    }
    let dir = firmware_dir();
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(&dir)
        .args(["build", "--release", "--quiet"]);
    // The image has its own target, profile and target directory: none of an enclosing
    // build's settings apply.
    for var in [
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_TARGET",
        "CARGO_BUILD_TARGET_DIR",
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_BUILD_RUSTFLAGS",
        "RUSTC_WRAPPER",
        "RUSTC_WORKSPACE_WRAPPER",
    ] {
        cmd.env_remove(var);
    }
    let status = cmd.status()?;
    if !status.success() {
        return Err(io::Error::other(format!(
            "cargo build --release in {} failed: {status}",
            dir.display()
        )));
    }
    let elf = dir.join("target/thumbv7em-none-eabihf/release/firmware");
    if elf.is_file() {
        Ok(elf)
    } else {
        Err(io::Error::new(
            io::ErrorKind::NotFound,
            format!("no image at {}", elf.display()),
        ))
    }
}

/// Another program of `firmware/mcu` (`src/bin/NAME.rs`), built by [`build_firmware`] next to
/// the firmware image.
pub fn program_path(firmware_elf: &Path, name: &str) -> PathBuf {
    firmware_elf.with_file_name(name)
}

/// A running QEMU with the firmware, its UART as a byte stream.
pub struct QemuLink {
    child: Child,
    /// The key record file QEMU loaded, removed with the link.
    record: Option<PathBuf>,
    pty: File,
    pty_path: PathBuf,
    read_timeout: Duration,
    console: Arc<Mutex<Vec<String>>>,
}

impl QemuLink {
    /// Starts QEMU on `elf` and opens its UART. Fails if QEMU cannot start, exits, or does not
    /// name its pty within [`BOOT_TIMEOUT`]. The firmware finds no key record: it serves the
    /// insecure all-zero key.
    pub fn boot(elf: &Path) -> io::Result<Self> {
        Self::boot_keyed(elf, None)
    }

    /// [`QemuLink::boot`], with `record` (a key record, `protocol::auth::key_record`) loaded at
    /// [`KEY_RECORD_ADDR`] before the firmware starts; `None` loads nothing.
    pub fn boot_keyed(elf: &Path, record: Option<&[u8]>) -> io::Result<Self> {
        let record = match record {
            None => None,
            Some(bytes) => {
                static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
                let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let path = std::env::temp_dir()
                    .join(format!("vigil-keyrec-{}-{n}.bin", std::process::id()));
                {
                    use std::os::unix::fs::OpenOptionsExt;
                    let mut f = OpenOptions::new()
                        .write(true)
                        .create(true)
                        .truncate(true)
                        .mode(0o600)
                        .open(&path)?;
                    f.write_all(bytes)?;
                }
                Some(path)
            }
        };
        let mut cmd = Command::new(QEMU);
        cmd.args(qemu_args()).arg(elf);
        if let Some(path) = &record {
            cmd.arg("-device").arg(format!(
                "loader,file={},addr={KEY_RECORD_ADDR:#x}",
                path.display()
            ));
        }
        let spawned = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn();
        let mut child = match spawned {
            Ok(c) => c,
            Err(e) => {
                if let Some(p) = &record {
                    let _ = std::fs::remove_file(p);
                }
                return Err(e);
            }
        };
        let console = Arc::new(Mutex::new(Vec::new()));
        let (tx, rx) = mpsc::channel();
        for stream in [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn Read + Send>),
            child
                .stderr
                .take()
                .map(|s| Box::new(s) as Box<dyn Read + Send>),
        ]
        .into_iter()
        .flatten()
        {
            let (console, tx) = (Arc::clone(&console), tx.clone());
            thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    if let Some(path) = pty_path_in(&line) {
                        let _ = tx.send(path);
                    }
                    console.lock().unwrap_or_else(|e| e.into_inner()).push(line);
                }
            });
        }
        drop(tx);
        let pty_path = match rx.recv_timeout(BOOT_TIMEOUT) {
            Ok(p) => p,
            Err(_) => {
                let _ = child.kill();
                let _ = child.wait();
                let said = console.lock().unwrap_or_else(|e| e.into_inner()).join("\n");
                return Err(io::Error::other(format!(
                    "QEMU did not open its serial pty within {BOOT_TIMEOUT:?}; it said:\n{said}"
                )));
            }
        };
        let pty = match open_raw(&pty_path) {
            Ok(f) => f,
            Err(e) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(e);
            }
        };
        Ok(QemuLink {
            child,
            record,
            pty,
            pty_path,
            read_timeout: DEFAULT_READ_TIMEOUT,
            console,
        })
    }

    /// How long `read` waits for the first byte before failing with `TimedOut`.
    pub fn set_read_timeout(&mut self, timeout: Duration) {
        self.read_timeout = timeout;
    }

    /// The pty QEMU connected the UART to.
    pub fn pty_path(&self) -> &Path {
        &self.pty_path
    }

    /// Waits up to `timeout` for QEMU to exit (a program that ends calls semihosting exit) and
    /// returns its status; `TimedOut` if it is still running.
    pub fn wait_exit(&mut self, timeout: Duration) -> io::Result<std::process::ExitStatus> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait()? {
                return Ok(status);
            }
            if std::time::Instant::now() >= deadline {
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    format!("QEMU still running after {timeout:?}"),
                ));
            }
            thread::sleep(Duration::from_millis(10));
        }
    }

    /// Everything QEMU and the firmware's semihosting printed so far, line by line.
    pub fn console(&self) -> Vec<String> {
        self.console
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

fn pty_path_in(line: &str) -> Option<PathBuf> {
    let rest = line.split("char device redirected to ").nth(1)?;
    let path = rest.split_whitespace().next()?;
    Some(PathBuf::from(path))
}

fn open_raw(path: &Path) -> io::Result<File> {
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(nix::libc::O_NOCTTY)
        .open(path)?;
    let mut t = tcgetattr(file.as_fd()).map_err(io::Error::from)?;
    cfmakeraw(&mut t);
    tcsetattr(file.as_fd(), SetArg::TCSANOW, &t).map_err(io::Error::from)?;
    Ok(file)
}

impl Read for QemuLink {
    /// Waits up to the read timeout for a byte, then returns what is there. `TimedOut` if
    /// none came; an error (EIO) once QEMU is gone.
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if buf.is_empty() {
            return Ok(0);
        }
        let timeout = PollTimeout::try_from(self.read_timeout).unwrap_or(PollTimeout::MAX);
        let mut fds = [PollFd::new(self.pty.as_fd(), PollFlags::POLLIN)];
        let ready = poll(&mut fds, timeout).map_err(io::Error::from)?;
        if ready == 0 {
            return Err(io::Error::new(
                io::ErrorKind::TimedOut,
                format!("no byte from the firmware within {:?}", self.read_timeout),
            ));
        }
        self.pty.read(buf)
    }
}

impl Write for QemuLink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.pty.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.pty.flush()
    }
}

impl Drop for QemuLink {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        if let Some(p) = &self.record {
            let _ = std::fs::remove_file(p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_pty_in_qemus_message() {
        assert_eq!(
            pty_path_in("char device redirected to /dev/pts/7 (label serial0)"),
            Some(PathBuf::from("/dev/pts/7"))
        );
        assert_eq!(pty_path_in("QEMU 7.2.0 monitor"), None);
    }
}
