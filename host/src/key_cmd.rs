//! Team keys on the command line (protocol/SPEC.md §4.1): `--key FILE` / `--insecure` of
//! `vigil sil`, `vigil hil` and `vigil planner`, and `vigil key new|record`.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use hil_sim::link::keys::{random_key, read_key_file, write_key_file};
use protocol::auth::key_record;
use protocol::Key;

use crate::sil::SilError;

/// The link's team key.
#[derive(Args, Debug, Default)]
pub struct KeyArgs {
    /// The team key file: exactly 64 hex digits (32 bytes) and at most a line end
    /// (`vigil key new FILE` writes one). Default with a link whose both ends are this
    /// program's (pty, inproc, QEMU): a fresh random key for the run. Required with `--port`,
    /// unless `--insecure`.
    #[arg(long, value_name = "FILE", conflicts_with = "insecure")]
    pub key: Option<PathBuf>,
    /// Speak the protocol under the documented all-zero key: the same frames, no protection
    /// (SPEC.md §4.1). For a board provisioned without a key.
    #[arg(long)]
    pub insecure: bool,
}

impl KeyArgs {
    /// The key: `--key`'s, the insecure key with `--insecure`, else a fresh random key, or a
    /// refusal (exit 2) when `on_port` (a board has its own key; it cannot be generated here).
    pub fn key(&self, on_port: bool) -> Result<Key, SilError> {
        match (&self.key, self.insecure) {
            (Some(path), _) => read_key_file(path).map_err(|e| SilError::Scenario(e.to_string())),
            (None, true) => Ok(Key::INSECURE),
            (None, false) if on_port => Err(SilError::Scenario(
                "--port needs the board's team key: --key FILE, or --insecure for a board \
                 provisioned without one"
                    .into(),
            )),
            (None, false) => random_key().map_err(|e| SilError::Run(e.to_string())),
        }
    }
}

/// `vigil key` actions.
#[derive(Subcommand, Debug)]
pub enum KeyAction {
    /// Write a fresh random team key to a new key file (mode 0600; never overwrites).
    New {
        /// The key file to create.
        file: PathBuf,
    },
    /// Write the firmware's key record of a key file (44 bytes, firmware/mcu/README.md,
    /// "Provisioning the key"), to flash at the board's key address or load under QEMU.
    Record {
        /// The key file.
        file: PathBuf,
        /// The record file to write.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Runs `vigil key …`; the error names the file or flag.
pub fn main(action: &KeyAction) -> Result<String, String> {
    match action {
        KeyAction::New { file } => {
            let key = random_key().map_err(|e| e.to_string())?;
            write_key_file(file, &key).map_err(|e| format!("{}: {e}", file.display()))?;
            Ok(format!("wrote a new team key to {}", file.display()))
        }
        KeyAction::Record { file, out } => {
            let key = read_key_file(file).map_err(|e| e.to_string())?;
            write_record(out, &key)?;
            Ok(format!(
                "wrote the key record of {} to {}",
                file.display(),
                out.display()
            ))
        }
    }
}

fn write_record(out: &Path, key: &Key) -> Result<(), String> {
    std::fs::write(out, key_record(key)).map_err(|e| format!("--out {}: {e}", out.display()))
}
