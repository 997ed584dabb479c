//! Studies made of many runs.
//!
//! - [`experiment`]: the paper's Fig. 2 and 3 as rows of runs, and their tables;
//! - [`sweep`]: Monte Carlo over seeds, per planner variant, with paired differences;
//! - [`grid`]: a sweep's parameter grid (`--set KEY=V1,V2,...`);
//! - [`plan`]: a sweep over a grid and seeds, and its outputs (sweep.md, sweep.json, runs.csv);
//! - [`shard`]: a sweep cut into deterministic slices (`--shard K/N`) and merged back.

pub mod experiment;
pub mod grid;
pub mod plan;
pub mod shard;
pub mod sweep;
mod sweep_plot;

/// Sets `value` at the dotted `path` of `table` (`experiment`'s module docs): a table's
/// field by name, an array's element by index; the value replaces what is there, or adds the
/// field if the table has none. A table the path goes through is added when the scenario has
/// none (`limits.accel` on a scenario without `[limits]`); a field that does not exist is then
/// refused by the scenario's own parser, by name.
pub(crate) fn set_path(
    table: &mut toml::Table,
    path: &str,
    value: toml::Value,
) -> Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    let (last, inner) = parts.split_last().ok_or("an empty key")?;
    if inner.is_empty() {
        table.insert((*last).to_string(), value);
        return Ok(());
    }
    let mut at = table
        .entry(inner[0].to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    for part in &inner[1..] {
        at = match at {
            toml::Value::Table(t) => Some(
                t.entry((*part).to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new())),
            ),
            toml::Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get_mut(i)),
            _ => None,
        }
        .ok_or_else(|| format!("the scenario has nothing at {part:?}"))?;
    }
    match at {
        toml::Value::Table(t) => {
            t.insert((*last).to_string(), value);
        }
        toml::Value::Array(a) => {
            let slot = last
                .parse::<usize>()
                .ok()
                .and_then(|i| a.get_mut(i))
                .ok_or_else(|| format!("the scenario has nothing at {last:?}"))?;
            *slot = value;
        }
        _ => return Err(format!("the scenario has nothing at {last:?}")),
    }
    Ok(())
}
