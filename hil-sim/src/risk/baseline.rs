//! The planner variants a run can use (`--planner`): the paper's risk-aware planner and two
//! baselines. Every variant is the same planner, solver and EKF; a baseline only changes the
//! zones in the Config the planner receives. The world, and the exact risk in the logs, always
//! use the scenario's true zone distributions.
//!
//! - **risk-aware** (the paper): the chance constraints eqs. 11 and 13 with the scenario's Σ
//!   and ε.
//! - **risk-neutral**: no zone constraints at all. The planner sends robots into the zones
//!   whenever tracking pays.
//! - **worst-case**: a deterministic clearance. Each zone's centre is taken as μ, and the
//!   robot keeps clear of it by the zone's disc plus k·σ_max:
//!   - ‖x − μ‖ ≥ r + k·σ_max for a sensing zone;
//!   - ‖x − μ‖ ≥ δ₂·c* + k·σ_max for a jammer;
//!
//!   where σ_max = √λ_max(Σ) and k = [`WORST_CASE_K`] = 3. It is the zone grown by three
//!   standard deviations along the zone's most uncertain axis, whatever the direction.
//!   It needs no new constraint type. Eq. 11 with Σ' = σ_max²·I and
//!   ε₁' = (1 − erf(k/√2))/2 reads
//!   `a·(μ − x) − r ≥ erf⁻¹(1 − 2ε₁')·√2·σ_max = k·σ_max`, and a·(μ − x) = ‖μ − x‖.
//!   Eq. 13 with ε₂' = 1 − ε₁' is the same.

use std::fmt;
use std::str::FromStr;

use nalgebra::Matrix2;
use planner::model::Config;

/// k of the worst-case baseline: the clearance is the zone's disc plus k·σ_max.
pub const WORST_CASE_K: f64 = 3.0;

/// Which planner a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, PartialOrd, Ord)]
pub enum PlannerKind {
    /// The paper's chance constraints (eqs. 11 and 13).
    #[default]
    RiskAware,
    /// No zone constraints.
    RiskNeutral,
    /// A deterministic clearance of the disc plus k·σ_max ([`WORST_CASE_K`]).
    WorstCase,
}

impl PlannerKind {
    /// Every variant, in the order of the sweep's tables.
    pub const ALL: [PlannerKind; 3] = [
        PlannerKind::RiskAware,
        PlannerKind::RiskNeutral,
        PlannerKind::WorstCase,
    ];

    /// The name on the command line and in the outputs.
    pub fn as_str(self) -> &'static str {
        match self {
            PlannerKind::RiskAware => "risk-aware",
            PlannerKind::RiskNeutral => "risk-neutral",
            PlannerKind::WorstCase => "worst-case",
        }
    }

    /// Turns the scenario's Config into the one this variant's planner receives.
    pub fn planner_config(self, config: &mut Config<f64>) {
        match self {
            PlannerKind::RiskAware => {}
            PlannerKind::RiskNeutral => {
                config.sensing_zones.clear();
                config.comm_zones.clear();
            }
            PlannerKind::WorstCase => {
                let eps = worst_case_tail();
                for z in config.sensing_zones.iter_mut() {
                    z.cov = Matrix2::identity() * z.cov.symmetric_eigenvalues().max();
                    z.eps = eps;
                }
                for z in config.comm_zones.iter_mut() {
                    z.cov = Matrix2::identity() * z.cov.symmetric_eigenvalues().max();
                    z.eps = 1.0 - eps;
                }
            }
        }
    }
}

/// (1 − erf(k/√2))/2 = erfc(k/√2)/2 for k = [`WORST_CASE_K`]: the one-sided normal tail
/// beyond k. For k = 3 it is 1.3499e-3.
pub fn worst_case_tail() -> f64 {
    0.5 * libm::erfc(WORST_CASE_K / std::f64::consts::SQRT_2)
}

impl serde::Serialize for PlannerKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> serde::Deserialize<'de> for PlannerKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

impl fmt::Display for PlannerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An unknown `--planner` name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownPlanner(pub String);

impl fmt::Display for UnknownPlanner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown planner {:?}; expected risk-aware, risk-neutral or worst-case",
            self.0
        )
    }
}

impl std::error::Error for UnknownPlanner {}

impl FromStr for PlannerKind {
    type Err = UnknownPlanner;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        PlannerKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| UnknownPlanner(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use planner::risk::RiskZone;

    #[test]
    fn the_worst_case_tail_is_three_sigma() {
        // Φ(−3) = 1.349898031630095e-3.
        assert!((worst_case_tail() - 1.349_898_031_630_095e-3).abs() < 1e-15);
    }

    /// The planner's margin factors √2·erf⁻¹(1 − 2ε₁') (eq. 11) and √2·erf⁻¹(2ε₂' − 1)
    /// (eq. 13) are k, and Σ' is isotropic: the constraint is ‖x − μ‖ ≥ disc + k·σ_max.
    #[test]
    fn the_planner_sees_a_k_sigma_clearance() {
        for name in ["fig2", "fig3"] {
            let mut c = Scenario::builtin(name).unwrap().unwrap().config().unwrap();
            PlannerKind::WorstCase.planner_config(&mut c);
            for z in &c.sensing_zones {
                let k = RiskZone::sensing(z).c;
                assert!((k - WORST_CASE_K).abs() < 1e-9, "{name}: {k}");
            }
            for z in &c.comm_zones {
                let k = RiskZone::comm(z).c;
                assert!((k - WORST_CASE_K).abs() < 1e-9, "{name}: {k}");
            }
            assert!(c.sensing_zones.len() + c.comm_zones.len() > 0);
        }
    }

    #[test]
    fn each_variant_changes_only_the_zones() {
        let s = Scenario::builtin("fig2").unwrap().unwrap();
        let base = s.config().unwrap();
        let mut neutral = base.clone();
        PlannerKind::RiskNeutral.planner_config(&mut neutral);
        assert!(neutral.sensing_zones.is_empty() && neutral.comm_zones.is_empty());
        assert_eq!(neutral.targets, base.targets);

        let mut worst = base.clone();
        PlannerKind::WorstCase.planner_config(&mut worst);
        worst.validate().expect("the worst-case config is valid");
        let (z, z0) = (&worst.sensing_zones[0], &base.sensing_zones[0]);
        assert_eq!((z.mean, z.radius), (z0.mean, z0.radius));
        assert_eq!(
            z.cov,
            Matrix2::identity() * z0.cov.symmetric_eigenvalues().max()
        );
        let mut aware = base.clone();
        PlannerKind::RiskAware.planner_config(&mut aware);
        assert_eq!(aware, base);
    }

    #[test]
    fn names_round_trip_and_an_unknown_name_is_refused() {
        for k in PlannerKind::ALL {
            assert_eq!(k.as_str().parse::<PlannerKind>(), Ok(k));
        }
        let e = "cautious".parse::<PlannerKind>().unwrap_err();
        assert!(e.to_string().contains("\"cautious\""), "{e}");
    }
}
