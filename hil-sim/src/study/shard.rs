//! A sweep cut into deterministic slices (`vigil sweep --shard K/N`) and merged back
//! (`vigil sweep merge DIR…`), for sweeps too big for one machine: a Slurm job array or GNU
//! parallel runs the N shards, and the merge writes the same `sweep.md`, `sweep.json` and
//! `runs.csv`, byte for byte, as the sweep run whole.
//!
//! Shard K of N (1 ≤ K ≤ N) runs the jobs whose index i in the sweep's order
//! ([`crate::study::plan::PlanMeta::jobs`]) has i mod N = K − 1: every shard gets every
//! point, planner and seed range in turn, so shards take about the same time. It writes
//! [`SHARD_FILE`], the plan's description and its runs with their job indices, in postcard
//! (exact f64s, NaN included, which JSON cannot carry), and its own `runs.csv` to read. The
//! merge refuses shards of different sweeps, a missing or repeated shard, and a shard that
//! lacks or repeats a job.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::study::plan::{write_runs_csv, GridResult, PlanMeta};
use crate::study::sweep::SweepRun;

/// The shard's file in its output folder.
pub const SHARD_FILE: &str = "shard.bin";

/// The shard file's format; a merge refuses any other.
pub const SHARD_FORMAT: u32 = 1;

/// `--shard K/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 1..=n.
    pub k: usize,
    /// Shards in all.
    pub n: usize,
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Shard, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("{s:?}: expected K/N, e.g. 3/8"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("{s:?}: {v:?} is not a whole number"))
        };
        let (k, n) = (parse(k)?, parse(n)?);
        if n == 0 || k == 0 || k > n {
            return Err(format!("{s:?}: need 1 ≤ K ≤ N"));
        }
        Ok(Shard { k, n })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl Shard {
    /// Whether job `i` (in the sweep's order) is this shard's.
    pub fn holds(&self, i: usize) -> bool {
        i % self.n == self.k - 1
    }
}

/// What a shard writes ([`SHARD_FILE`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardFile {
    /// [`SHARD_FORMAT`].
    pub format: u32,
    /// The sweep's description: every shard of one sweep has the same.
    pub meta: PlanMeta,
    /// This shard, 1..=n.
    pub k: u32,
    /// Shards in all.
    pub n: u32,
    /// Its runs, each with its job index.
    pub runs: Vec<(u32, SweepRun)>,
}

impl ShardFile {
    /// Writes [`SHARD_FILE`] and the shard's own `runs.csv` into `out` (which must exist).
    pub fn write(&self, out: &Path) -> std::io::Result<()> {
        let bytes = postcard::to_stdvec(self).map_err(std::io::Error::other)?;
        std::fs::write(out.join(SHARD_FILE), bytes)?;
        let jobs = self.meta.jobs();
        write_runs_csv(
            &out.join("runs.csv"),
            &self.meta.keys,
            self.runs.iter().map(|(i, run)| {
                let point = jobs.get(*i as usize).map_or(0, |j| j.point);
                (self.meta.points[point].as_slice(), run)
            }),
        )
    }

    /// Reads `dir`'s [`SHARD_FILE`].
    pub fn read(dir: &Path) -> Result<ShardFile, MergeError> {
        let path = dir.join(SHARD_FILE);
        let bytes =
            std::fs::read(&path).map_err(|e| MergeError::Read(path.clone(), e.to_string()))?;
        let file: ShardFile = postcard::from_bytes(&bytes)
            .map_err(|e| MergeError::Read(path.clone(), format!("not a shard file: {e}")))?;
        if file.format != SHARD_FORMAT {
            return Err(MergeError::Read(
                path,
                format!(
                    "shard format {}, this build reads {SHARD_FORMAT}",
                    file.format
                ),
            ));
        }
        Ok(file)
    }
}

/// Why shards could not be merged.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MergeError {
    /// A shard file is missing or unreadable.
    Read(PathBuf, String),
    /// No shard given.
    Empty,
    /// Two shards are of different sweeps (the field that differs).
    Mismatch(PathBuf, &'static str),
    /// A shard number appears twice, or one is missing.
    Shards(String),
    /// A job is missing or run twice.
    Jobs(String),
}

impl fmt::Display for MergeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MergeError::Read(p, why) => write!(f, "{}: {why}", p.display()),
            MergeError::Empty => f.write_str("no shard folders given"),
            MergeError::Mismatch(p, field) => write!(
                f,
                "{}: not a shard of the same sweep as the first ({field} differs)",
                p.display()
            ),
            MergeError::Shards(why) | MergeError::Jobs(why) => f.write_str(why),
        }
    }
}

impl std::error::Error for MergeError {}

/// Merges the shards in `dirs` into the whole sweep's result.
pub fn merge(dirs: &[PathBuf]) -> Result<GridResult, MergeError> {
    let files = dirs
        .iter()
        .map(|d| ShardFile::read(d).map(|f| (d.clone(), f)))
        .collect::<Result<Vec<_>, _>>()?;
    let ((_, first), rest) = files.split_first().ok_or(MergeError::Empty)?;
    for (dir, f) in rest {
        let differs = if f.meta.base_toml != first.meta.base_toml {
            Some("the scenario")
        } else if f.meta.keys != first.meta.keys || f.meta.points != first.meta.points {
            Some("the grid")
        } else if f.meta.planners != first.meta.planners {
            Some("the planners")
        } else if (f.meta.first_seed, f.meta.runs) != (first.meta.first_seed, first.meta.runs) {
            Some("the seeds")
        } else if f.meta.ticks != first.meta.ticks {
            Some("the ticks")
        } else if f.n != first.n {
            Some("the shard count N")
        } else {
            None
        };
        if let Some(field) = differs {
            return Err(MergeError::Mismatch(dir.clone(), field));
        }
    }
    let n = first.n as usize;
    let mut seen = vec![false; n];
    for (dir, f) in &files {
        let k = f.k as usize;
        if k == 0 || k > n || std::mem::replace(&mut seen[k - 1], true) {
            return Err(MergeError::Shards(format!(
                "{}: shard {}/{} given twice or out of range",
                dir.display(),
                f.k,
                f.n
            )));
        }
    }
    let missing: Vec<String> = (1..=n)
        .filter(|k| !seen[k - 1])
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(MergeError::Shards(format!(
            "missing shards: {}",
            missing.join(", ")
        )));
    }
    let meta = first.meta.clone();
    let total = meta.jobs().len();
    let mut slots: Vec<Option<SweepRun>> = vec![None; total];
    for (dir, f) in files {
        let shard = Shard { k: f.k as usize, n };
        for (i, run) in f.runs {
            let i = i as usize;
            if i >= total || !shard.holds(i) || slots[i].replace(run).is_some() {
                return Err(MergeError::Jobs(format!(
                    "{}: job {i} is not shard {shard}'s or appears twice",
                    dir.display()
                )));
            }
        }
    }
    let all = slots
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.ok_or_else(|| MergeError::Jobs(format!("job {i} is in no shard"))))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(GridResult::of(meta, all))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_numbers_parse_and_partition_the_jobs() {
        let s: Shard = "2/3".parse().unwrap();
        assert_eq!(s, Shard { k: 2, n: 3 });
        let owners: Vec<usize> = (0..7)
            .map(|i| {
                (1..=3)
                    .filter(|&k| Shard { k, n: 3 }.holds(i))
                    .collect::<Vec<_>>()
            })
            .map(|v| {
                assert_eq!(v.len(), 1, "every job in exactly one shard");
                v[0]
            })
            .collect();
        assert_eq!(owners, [1, 2, 3, 1, 2, 3, 1]);
        for bad in ["0/3", "4/3", "1/0", "1", "a/b"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
