//! A sweep's parameter grid: `--set KEY=V1,V2,…`, one or more times.
//!
//! KEY is a dotted path into the scenario's TOML, as in an experiment's `set`
//! ([`crate::study::experiment`]): `w_control`, `limits.accel`, `sensing_zones.0.eps`,
//! `sensing_zones.0.cov`. The values are TOML values separated by commas, read as the TOML
//! array `[V1, V2, …]`, so `--set sensing_zones.0.cov=[[0.2,0],[0,0.2]],[[0.05,0],[0,0.05]]`
//! gives two matrices; a bare word (`--set formulation=paper,flyable`) is a string. The grid is
//! the Cartesian product of the settings, the first one varying slowest. Every point's scenario
//! is built and validated before anything runs; an error names the `--set` key, the value and
//! the scenario field.

use std::fmt;
use std::str::FromStr;

use crate::scenario::{Scenario, ScenarioError};
use crate::study::set_path;

/// One `--set KEY=V1,V2,…`.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// The dotted path.
    pub key: String,
    /// Its values, in the order given.
    pub values: Vec<toml::Value>,
}

impl FromStr for Setting {
    type Err = String;

    fn from_str(s: &str) -> Result<Setting, String> {
        let (key, list) = s
            .split_once('=')
            .ok_or_else(|| format!("{s:?}: expected KEY=V1,V2,…"))?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(str::is_empty) {
            return Err(format!(
                "{key:?}: not a dotted path (e.g. w_control, limits.accel)"
            ));
        }
        let values = parse_values(list.trim()).ok_or_else(|| {
            format!("{key}: {list:?} is not a comma-separated list of TOML values")
        })?;
        if values.is_empty() {
            return Err(format!("{key}: no values"));
        }
        Ok(Setting {
            key: key.to_string(),
            values,
        })
    }
}

/// `V1,V2,…` as the TOML array `[V1, V2, …]`; failing that, each comma-separated item as a
/// TOML value or else as a bare string.
fn parse_values(list: &str) -> Option<Vec<toml::Value>> {
    let as_array = |text: &str| -> Option<Vec<toml::Value>> {
        let doc: toml::Table = toml::from_str(&format!("v = [{text}]")).ok()?;
        match doc.get("v")? {
            toml::Value::Array(a) => Some(a.clone()),
            _ => None,
        }
    };
    as_array(list).or_else(|| {
        list.split(',')
            .map(str::trim)
            .map(|item| {
                if item.is_empty() {
                    return None;
                }
                Some(
                    as_array(item)
                        .and_then(|mut v| v.pop())
                        .unwrap_or_else(|| toml::Value::String(item.to_string())),
                )
            })
            .collect()
    })
}

/// One point of the grid: a value per setting.
#[derive(Debug, Clone, PartialEq)]
pub struct Point(pub Vec<(String, toml::Value)>);

impl Point {
    /// The values as they go in runs.csv and the table: TOML, compact.
    pub fn values(&self) -> Vec<String> {
        self.0.iter().map(|(_, v)| render(v)).collect()
    }

    /// `key = value, …`; empty for the one point of a sweep without `--set`.
    pub fn label(&self) -> String {
        self.0
            .iter()
            .map(|(k, v)| format!("{k} = {}", render(v)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The base scenario with this point's values set, parsed and validated.
    pub fn scenario(&self, base: &toml::Table) -> Result<Scenario, String> {
        let mut table = base.clone();
        for (key, value) in &self.0 {
            set_path(&mut table, key, value.clone())
                .map_err(|e| format!("--set {key}={}: {e}", render(value)))?;
        }
        let text = toml::to_string(&table).map_err(|e| format!("--set: {e}"))?;
        Scenario::from_toml(&text).map_err(|e| {
            let (path, reason) = match e {
                ScenarioError::Parse { path, reason } | ScenarioError::Invalid { path, reason } => {
                    (path, reason)
                }
            };
            format!("--set {}: {path}: {reason}", self.label())
        })
    }
}

/// A TOML value on one line (`0.0001`, `"paper"`, `[[0.2, 0.0], [0.0, 0.2]]`).
pub fn render(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The grid of every `--set`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Grid(pub Vec<Setting>);

impl Grid {
    /// The settings' keys, in order.
    pub fn keys(&self) -> Vec<String> {
        self.0.iter().map(|s| s.key.clone()).collect()
    }

    /// Every point, the first setting varying slowest; one empty point without settings.
    pub fn points(&self) -> Vec<Point> {
        let mut points = vec![Point(Vec::new())];
        for setting in &self.0 {
            points = points
                .into_iter()
                .flat_map(|p| {
                    setting.values.iter().map(move |v| {
                        let mut q = p.0.clone();
                        q.push((setting.key.clone(), v.clone()));
                        Point(q)
                    })
                })
                .collect();
        }
        points
    }
}

impl fmt::Display for Point {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.label())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(s: &str) -> Setting {
        s.parse().unwrap()
    }

    #[test]
    fn values_are_toml_numbers_matrices_or_bare_words() {
        assert_eq!(
            set("w_control=1e-4,3e-4").values,
            [toml::Value::Float(1e-4), toml::Value::Float(3e-4)]
        );
        assert_eq!(set("formulation=paper,flyable").values.len(), 2);
        assert_eq!(render(&set("formulation=paper,flyable").values[0]), "paper");
        let cov = set("sensing_zones.0.cov=[[0.2,0.0],[0.0,0.2]],[[0.05,0.0],[0.0,0.05]]");
        assert_eq!(cov.values.len(), 2);
        assert_eq!(render(&cov.values[1]), "[[0.05, 0.0], [0.0, 0.05]]");
        assert!("w_control"
            .parse::<Setting>()
            .unwrap_err()
            .contains("KEY=V1,V2"));
        assert!("=1".parse::<Setting>().unwrap_err().contains("dotted path"));
        assert!("a..b=1"
            .parse::<Setting>()
            .unwrap_err()
            .contains("dotted path"));
        assert!("w_control="
            .parse::<Setting>()
            .unwrap_err()
            .contains("w_control"));
    }

    #[test]
    fn the_grid_is_the_product_with_the_first_setting_slowest() {
        let g = Grid(vec![set("a=1,2"), set("b=3,4,5")]);
        let labels: Vec<String> = g.points().iter().map(Point::label).collect();
        assert_eq!(
            labels,
            [
                "a = 1, b = 3",
                "a = 1, b = 4",
                "a = 1, b = 5",
                "a = 2, b = 3",
                "a = 2, b = 4",
                "a = 2, b = 5"
            ]
        );
        assert_eq!(Grid::default().points(), vec![Point(Vec::new())]);
    }

    #[test]
    fn a_point_builds_a_validated_scenario_and_errors_name_the_key() {
        let base: toml::Table = toml::from_str(Scenario::builtin_text("fig3").unwrap()).unwrap();
        let g = Grid(vec![set("w_control=0.002,0.02")]);
        let s = g.points()[1].scenario(&base).unwrap();
        assert!((s.mission.w_control - 0.02).abs() < 1e-15);
        let bad = Grid(vec![set("w_contrl=0.1")]).points()[0].scenario(&base);
        assert!(
            bad.unwrap_err().contains("w_contrl"),
            "an unknown field is named"
        );
        let invalid = Grid(vec![set("w_control=-1")]).points()[0].scenario(&base);
        assert!(invalid.unwrap_err().contains("w_control"));
    }
}
