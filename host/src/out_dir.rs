//! Where a run writes its outputs: never over an earlier run's (issue #16).
//!
//! Without `--out`, a command writes to its default folder (`runs/<scenario>-<seed>/`,
//! `runs/sweep-<scenario>/`, …); when that already holds files, to the first of `<default>.2`,
//! `<default>.3`, … that does not exist or is empty. An `--out` that names a folder with files
//! in it is refused (exit 2, naming `--out`) unless `--force` is given.

use std::path::{Path, PathBuf};

use crate::sil::SilError;

/// The folder to write to: `given` (checked) or the first free one from `default`.
pub fn resolve(given: Option<&Path>, default: PathBuf, force: bool) -> Result<PathBuf, SilError> {
    match given {
        Some(p) if !force && holds_files(p) => Err(SilError::Scenario(format!(
            "--out: {} already holds files (an earlier run's?); pass --force to write into it, \
             or leave --out out to get a new folder",
            p.display()
        ))),
        Some(p) => Ok(p.to_path_buf()),
        None => Ok(first_free(default)),
    }
}

/// `default`, or `default.K` for the least K ≥ 2 that does not hold files.
fn first_free(default: PathBuf) -> PathBuf {
    if !holds_files(&default) {
        return default;
    }
    let name = default.as_os_str().to_os_string();
    (2u64..)
        .map(|k| {
            let mut n = name.clone();
            n.push(format!(".{k}"));
            PathBuf::from(n)
        })
        .find(|p| !holds_files(p))
        .unwrap_or(default)
}

/// Whether `p` exists and is not an empty folder (a file counts: it cannot be written into).
fn holds_files(p: &Path) -> bool {
    match p.read_dir() {
        Ok(mut entries) => entries.next().is_some(),
        Err(_) => p.exists(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_run_gets_a_new_folder_and_the_first_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("fig3-1");
        assert_eq!(resolve(None, base.clone(), false).unwrap(), base);
        std::fs::create_dir_all(&base).unwrap();
        // An empty folder is free.
        assert_eq!(resolve(None, base.clone(), false).unwrap(), base);
        std::fs::write(base.join("summary.json"), "{}").unwrap();
        let second = resolve(None, base.clone(), false).unwrap();
        assert_eq!(second, dir.path().join("fig3-1.2"));
        std::fs::create_dir_all(&second).unwrap();
        std::fs::write(second.join("summary.json"), "{}").unwrap();
        assert_eq!(
            resolve(None, base.clone(), false).unwrap(),
            dir.path().join("fig3-1.3")
        );
        assert_eq!(
            std::fs::read_to_string(base.join("summary.json")).unwrap(),
            "{}"
        );
    }

    #[test]
    fn a_non_empty_out_is_refused_naming_the_flag_unless_forced() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("mine");
        // Absent or empty: used as given.
        assert_eq!(resolve(Some(&out), PathBuf::new(), false).unwrap(), out);
        std::fs::create_dir_all(&out).unwrap();
        assert_eq!(resolve(Some(&out), PathBuf::new(), false).unwrap(), out);
        std::fs::write(out.join("ticks.csv"), "tick\n").unwrap();
        match resolve(Some(&out), PathBuf::new(), false) {
            Err(SilError::Scenario(e)) => assert!(e.starts_with("--out: "), "{e}"),
            other => panic!("not refused: {other:?}"),
        }
        assert_eq!(resolve(Some(&out), PathBuf::new(), true).unwrap(), out);
    }
}
