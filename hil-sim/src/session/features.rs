//! What the planner's build can plan against what the Config asks of it.
//!
//! A planner built without one of its optional features (the MCU images: the zone belief, the
//! rescue and the screening are crate features of `planner`) plans a Config that asks for it as
//! if it had not: `belief = "posterior"` as `"prior"`, `jammed = "rescue"` as `"ignore"`,
//! `parked = "pull"` as `"stay"` (protocol/SPEC.md §5.2). Its HelloAck says which it has
//! ([`protocol::Features`], §5.1). The session then refuses to run such a Config
//! ([`super::RunError::MissingFeature`], naming the field) unless the run opts in
//! ([`super::RunOptions::allow_missing_features`], `--allow-missing-features`): then each such
//! field is set, in the Config sent, to what the planner will do without the feature, so the
//! Config on record, the host's mirror and `summary.json` (`planned_without`) say what the
//! robots were planned with.
//!
//! A feature that has nothing to act on in the Config is not asked for: the belief without
//! danger zones, the rescue of jammed robots without communication zones ([`missing`]).
//!
//! Why refuse by default: a field team that asked for the attack-informed belief and got the
//! prior has robots that keep walking into the zone that just attacked them, with nothing in
//! the logs to tell why. Flying an older image knowingly is a decision, made once on the
//! command line and kept in the run's record.
//!
//! The screening is a speed-up that leaves the problem as it is (it drops only constraints
//! proved inactive): no Config field asks for it, and its absence is reported
//! (`summary.json`'s `planner_features`), never refused.

use protocol::{BeliefMode, Config, Features, JammedPolicy, ParkedPolicy};
use serde::Serialize;

/// A Config field whose value needs a feature the planner's build lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Missing {
    /// The Config field (its scenario name).
    pub field: &'static str,
    /// Its value in the Config as the scenario asks.
    pub asked: &'static str,
    /// The value the planner plans with instead.
    pub planned: &'static str,
    /// The planner feature it needs.
    pub feature: &'static str,
}

/// Every field of `config` that asks for a feature `has` lacks, in wire order. A field whose
/// feature has nothing to act on in `config` is not missing: the belief without danger zones
/// (it conditions the zones' priors on their attacks: with none, the posterior is the prior),
/// the rescue of jammed robots without communication zones (nothing jams).
pub fn missing(config: &Config, has: &Features) -> Vec<Missing> {
    let mut out = Vec::new();
    let zones = !(config.sensing_zones.is_empty() && config.comm_zones.is_empty());
    if config.belief == BeliefMode::Posterior && !has.belief && zones {
        out.push(Missing {
            field: "belief",
            asked: "posterior",
            planned: "prior",
            feature: "belief",
        });
    }
    if config.jammed == JammedPolicy::Rescue && !has.rescue && !config.comm_zones.is_empty() {
        out.push(Missing {
            field: "jammed",
            asked: "rescue",
            planned: "ignore",
            feature: "rescue",
        });
    }
    if config.parked == ParkedPolicy::Pull && !has.rescue {
        out.push(Missing {
            field: "parked",
            asked: "pull",
            planned: "stay",
            feature: "rescue",
        });
    }
    out
}

/// Sets every field of `config` that asks for a feature `has` lacks to what the planner plans
/// without it; returns those fields ([`missing`] before the change).
pub fn degrade(config: &mut Config, has: &Features) -> Vec<Missing> {
    let changed = missing(config, has);
    for m in &changed {
        match m.field {
            "belief" => config.belief = BeliefMode::Prior,
            "jammed" => config.jammed = JammedPolicy::Ignore,
            _ => config.parked = ParkedPolicy::Stay,
        }
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn fig3_wire() -> Config {
        let s = Scenario::builtin("fig3").unwrap().unwrap();
        planner::wire::emit_config(&s.config_with_prior_means(None).unwrap()).unwrap()
    }

    #[test]
    fn a_planner_with_every_feature_misses_nothing() {
        let mut c = fig3_wire();
        c.jammed = JammedPolicy::Rescue;
        c.parked = ParkedPolicy::Pull;
        assert!(missing(&c, &Features::ALL).is_empty());
        let before = c.clone();
        assert!(degrade(&mut c, &Features::ALL).is_empty());
        assert_eq!(c, before);
    }

    #[test]
    fn each_field_is_named_and_set_to_what_is_planned() {
        let mut c = fig3_wire();
        assert_eq!(c.belief, BeliefMode::Posterior, "fig3's default");
        c.jammed = JammedPolicy::Rescue;
        c.parked = ParkedPolicy::Pull;
        let fields: Vec<_> = missing(&c, &Features::NONE)
            .iter()
            .map(|m| (m.field, m.feature))
            .collect();
        assert_eq!(
            fields,
            [
                ("belief", "belief"),
                ("jammed", "rescue"),
                ("parked", "rescue")
            ]
        );
        // The screening asks nothing of the Config.
        let no_screening = Features {
            screening: false,
            ..Features::ALL
        };
        assert!(missing(&c, &no_screening).is_empty());
        let changed = degrade(&mut c, &Features::NONE);
        assert_eq!(changed.len(), 3);
        assert_eq!(
            (c.belief, c.jammed, c.parked),
            (BeliefMode::Prior, JammedPolicy::Ignore, ParkedPolicy::Stay)
        );
        assert!(missing(&c, &Features::NONE).is_empty());
    }

    #[test]
    fn a_feature_with_nothing_to_act_on_is_not_missing() {
        let mut c = fig3_wire();
        c.jammed = JammedPolicy::Rescue;
        let none = Features::NONE;
        assert_eq!(
            missing(&c, &none).len(),
            2,
            "fig3 has a jammer: belief and rescue"
        );
        c.comm_zones.clear();
        let m = missing(&c, &none);
        assert_eq!(m.len(), 0, "no zones left: {m:?}");
        c.parked = ParkedPolicy::Pull;
        assert_eq!(
            missing(&c, &none)[0].field,
            "parked",
            "the pull needs no zone"
        );
    }
}
