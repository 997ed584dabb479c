//! `vigil hil`: the world here, the planner on the firmware: the image under QEMU (`--qemu`) or
//! a board on a serial port (`--port DEV`). The same run loop and outputs as `vigil sil`, with
//! a longer default tick timeout (the firmware applies its own f32 solver tolerance). Formats:
//! README.md, "vigil hil".

use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::{ArgGroup, Args};
use hil_sim::link::serial::{PtyLink, SerialLink};
use hil_sim::link::Link;
use hil_sim::report::output::Summary;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use qemu_link::{build_firmware, QemuLink};

use crate::sil::{execute, run_err, ScenarioArgs, SilError};

/// `vigil hil` arguments.
#[derive(Args, Debug)]
#[command(group(ArgGroup::new("target").required(true).args(["qemu", "port"])))]
pub struct HilArgs {
    /// Run the firmware image under QEMU (`qemu-system-arm -M mps2-an386 -icount shift=0`).
    #[arg(long)]
    pub qemu: bool,
    /// The QEMU image; default: built by `cargo build --release` in firmware/mcu, or
    /// `$VIGIL_FIRMWARE_ELF`.
    #[arg(long, requires = "qemu")]
    pub elf: Option<PathBuf>,
    /// A board running the firmware on this serial device (e.g. /dev/ttyACM0).
    #[arg(long)]
    pub port: Option<String>,
    /// Baud rate for `--port`.
    #[arg(long, default_value_t = 115_200, requires = "port")]
    pub baud: u32,
    /// Scenario, output folder, seed, ticks.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// How long to wait for each answer (ms); the f32 planner runs emulated or on an MCU.
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
    /// The team key (under QEMU: loaded into the image's key record, firmware/mcu/README.md).
    #[command(flatten)]
    pub key: crate::key_cmd::KeyArgs,
}

/// The QEMU image: `--elf`, else [`build_firmware`].
fn firmware_elf(elf: Option<&Path>) -> Result<PathBuf, SilError> {
    match elf {
        Some(p) if p.is_file() => Ok(p.to_path_buf()),
        Some(p) => Err(SilError::Run(format!(
            "--elf {}: no such file",
            p.display()
        ))),
        None => {
            // A prebuilt image named by the environment needs no build and no source tree.
            if std::env::var_os(qemu_link::FIRMWARE_ELF_VAR).is_none() {
                let dir = qemu_link::firmware_dir();
                if !dir.join("Cargo.toml").is_file() {
                    return Err(SilError::Run(format!(
                        "firmware image: no firmware source at {} (this binary was built from \
                         another tree); pass --elf FILE, or set {}=FILE",
                        dir.display(),
                        qemu_link::FIRMWARE_ELF_VAR
                    )));
                }
            }
            let spinner = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            spinner.set_style(
                ProgressStyle::with_template("{spinner} {msg} {elapsed}")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            spinner.set_message(
                "building the firmware image (cargo build --release in firmware/mcu; the first \
                 build takes a minute or two, later ones a second)",
            );
            spinner.enable_steady_tick(Duration::from_millis(200));
            let started = std::time::Instant::now();
            let built = build_firmware();
            spinner.finish_and_clear();
            let elf = built.map_err(|e| SilError::Run(format!("firmware image: {e}")))?;
            let elf = elf.canonicalize().unwrap_or(elf);
            eprintln!(
                "firmware image: {} (checked or built in {:.1} s)",
                elf.display(),
                started.elapsed().as_secs_f64()
            );
            Ok(elf)
        }
    }
}

/// Runs `vigil hil`; returns the summary and the output folder.
pub fn main(args: &HilArgs) -> Result<(Summary, PathBuf), SilError> {
    let key = args.key.key(args.port.is_some())?;
    let (s, opts, out) = args.scenario.load(Duration::from_millis(args.timeout_ms))?;
    let faults = args.scenario.faults.clone().unwrap_or_default();
    let link: Box<dyn Link> = match &args.port {
        Some(dev) => Box::new(
            PtyLink::open(dev, args.baud, &key)
                .map_err(run_err)?
                .with_faults(faults, opts.seed),
        ),
        None => {
            let elf = firmware_elf(args.elf.as_deref())?;
            // An insecure run boots the image with no key record (the firmware then serves
            // the all-zero key); otherwise QEMU's loader puts the key's record in.
            let record = (!key.is_insecure()).then(|| protocol::auth::key_record(&key));
            let qemu = QemuLink::boot_keyed(&elf, record.as_ref().map(|r| &r[..]))
                .map_err(|e| SilError::Run(format!("booting {} in QEMU: {e}", elf.display())))?;
            Box::new(SerialLink::qemu(qemu, &key).with_faults(faults, opts.seed))
        }
    };
    execute(&s, &opts, link, out)
}
