//! Run-level risk (issue #13, item 5): what the per-tick chance constraints do not show.
//!
//! Eqs. 11 and 13 bound the probability of an attack at each tick. Over a whole run, what
//! matters to a team is also how attacks cluster: a robot jammed on one tick that is jammed
//! again on the next is stuck (its link is lost, so it stops, and its c* grows as its
//! teammates move on). Per robot and tick, from the world's truth (`RobotRecord::attacked`,
//! `jammed`):
//!
//! - the share of robot-ticks attacked (inside a true sensing disc) and jammed, and of ticks
//!   with any robot jammed;
//! - P(jammed at k + 1 | jammed at k), over every robot and pair of consecutive ticks: about
//!   the per-tick share for independent events, near 1 when jam spells persist;
//! - the longest jammed spell (consecutive ticks of one robot), and how many spells were longer
//!   than [`LONG_SPELL`] ticks;
//! - the `stuck` events (issue #13, item 4; [`crate::session::stuck`]).
//!
//! [`RunRiskCounter`] takes one tick at a time, in memory that does not grow with the run.

use serde::{Deserialize, Serialize};

use crate::session::TickRecord;

/// A jammed spell longer than this many ticks is counted as long (3 s at dt = 0.1 s).
pub const LONG_SPELL: u32 = 30;

/// The run-level risk figures (summary.json `run_risk`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunRisk {
    /// Robot-ticks counted.
    pub robot_ticks: u64,
    /// The share of robot-ticks inside a true sensing disc.
    pub attacked_share: f64,
    /// The share of robot-ticks jammed.
    pub jammed_share: f64,
    /// The share of ticks with at least one robot jammed.
    pub ticks_any_jammed_share: f64,
    /// P(jammed at the next tick | jammed now), over robots and consecutive ticks; `None` when
    /// no robot was ever jammed before the last tick.
    pub jammed_again: Option<f64>,
    /// Robot-ticks jammed that have a next tick (the chance's denominator, for pooling runs).
    pub jammed_with_next: u64,
    /// Of those, jammed on the next tick too (its numerator).
    pub jammed_next_too: u64,
    /// The longest run of consecutive jammed ticks of one robot.
    pub longest_jammed_spell: u32,
    /// Jammed spells longer than [`LONG_SPELL`] ticks.
    pub long_jammed_spells: u32,
    /// `stuck` events ([`crate::session::stuck`]).
    #[serde(default)]
    pub stuck_events: u32,
}

/// Counts [`RunRisk`] tick by tick.
#[derive(Debug, Clone, Default)]
pub struct RunRiskCounter {
    ticks: u64,
    robot_ticks: u64,
    attacked: u64,
    jammed: u64,
    ticks_any_jammed: u64,
    /// Robot-ticks jammed with a next tick, and those jammed on that next tick too.
    jammed_with_next: u64,
    jammed_again: u64,
    /// Per robot: its current jammed spell.
    spell: Vec<u32>,
    longest: u32,
    long_spells: u32,
    stuck: u32,
}

impl RunRiskCounter {
    /// Counts one tick (ticks in order).
    pub fn push(&mut self, t: &TickRecord) {
        if self.spell.len() < t.robots.len() {
            self.spell.resize(t.robots.len(), 0);
        }
        self.ticks += 1;
        let mut any = false;
        for (r, spell) in t.robots.iter().zip(self.spell.iter_mut()) {
            self.robot_ticks += 1;
            self.attacked += u64::from(r.attacked);
            self.jammed += u64::from(r.jammed);
            self.stuck += u32::from(r.stuck);
            any |= r.jammed;
            if *spell > 0 {
                self.jammed_with_next += 1;
                self.jammed_again += u64::from(r.jammed);
            }
            if r.jammed {
                *spell += 1;
                self.longest = self.longest.max(*spell);
            } else {
                if *spell > LONG_SPELL {
                    self.long_spells += 1;
                }
                *spell = 0;
            }
        }
        self.ticks_any_jammed += u64::from(any);
    }

    /// The figures so far (a spell still going at the end counts).
    pub fn summary(&self) -> RunRisk {
        let share = |n: u64, of: u64| if of == 0 { 0.0 } else { n as f64 / of as f64 };
        RunRisk {
            robot_ticks: self.robot_ticks,
            attacked_share: share(self.attacked, self.robot_ticks),
            jammed_share: share(self.jammed, self.robot_ticks),
            ticks_any_jammed_share: share(self.ticks_any_jammed, self.ticks),
            jammed_again: (self.jammed_with_next > 0)
                .then(|| share(self.jammed_again, self.jammed_with_next)),
            jammed_with_next: self.jammed_with_next,
            jammed_next_too: self.jammed_again,
            longest_jammed_spell: self.longest,
            long_jammed_spells: self.long_spells
                + self
                    .spell
                    .iter()
                    .filter(|&&s| s > LONG_SPELL)
                    .map(|_| 1)
                    .sum::<u32>(),
            stuck_events: self.stuck,
        }
    }

    /// The figures of a whole run.
    pub fn of(ticks: &[TickRecord]) -> RunRisk {
        let mut c = RunRiskCounter::default();
        for t in ticks {
            c.push(t);
        }
        c.summary()
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "exact small fractions")]
mod tests {
    use super::*;
    use crate::session::{Answer, RobotRecord};
    use nalgebra::Vector2;

    /// Ticks from per-robot jam patterns ('J' jammed, 'A' attacked, 'S' found stuck, '.' none).
    fn ticks(patterns: &[&str]) -> Vec<TickRecord> {
        let len = patterns[0].len();
        (0..len)
            .map(|k| TickRecord {
                tick: u32::try_from(k).unwrap(),
                time: 0.1 * k as f64,
                robots: patterns
                    .iter()
                    .map(|p| {
                        let c = p.as_bytes()[k];
                        RobotRecord {
                            position: Vector2::zeros(),
                            applied: [0.0; 2],
                            sensor_ok: c != b'A',
                            attacked: c == b'A',
                            jammed: c == b'J',
                            c_star: 0.0,
                            stuck: c == b'S',
                        }
                    })
                    .collect(),
                targets: Vec::new(),
                answer: Answer::NoReply,
                iterations: 0,
                cost: 0,
                round_trip_us: 0,
                risk: Vec::new(),
                zones: Vec::new(),
            })
            .collect()
    }

    #[test]
    fn spells_and_the_chance_of_being_jammed_again_are_counted_per_robot() {
        // Robot 0: spells of 3 and 1; robot 1: attacked twice, one spell of 2 at the end.
        let r = RunRiskCounter::of(&ticks(&["JJJ..J..", ".AA...JJ"]));
        assert_eq!(r.robot_ticks, 16);
        assert_eq!(r.jammed_share, 6.0 / 16.0);
        assert_eq!(r.attacked_share, 2.0 / 16.0);
        assert_eq!(r.ticks_any_jammed_share, 6.0 / 8.0);
        // Jammed with a next tick: robot 0 at ticks 0, 1, 2, 5 (again at 1, 2: 2 of 4); robot 1
        // at tick 6 (again at 7: 1 of 1). The spell still going at the end has no next tick.
        assert_eq!(r.jammed_again, Some(3.0 / 5.0));
        assert_eq!(r.longest_jammed_spell, 3);
        assert_eq!(r.long_jammed_spells, 0);
        assert_eq!(RunRiskCounter::of(&ticks(&["...."])).jammed_again, None);
    }

    #[test]
    fn stuck_events_are_counted_over_the_robots() {
        let r = RunRiskCounter::of(&ticks(&["..S...S", ".S....."]));
        assert_eq!(r.stuck_events, 3);
        assert_eq!(r.jammed_share, 0.0);
    }

    #[test]
    fn a_spell_longer_than_the_limit_is_long_whether_or_not_it_ended() {
        let long = "J".repeat(31);
        let ended = format!("{long}.");
        let going = format!("{long}J");
        let r = RunRiskCounter::of(&ticks(&[&ended, &going]));
        assert_eq!(r.longest_jammed_spell, 32);
        assert_eq!(r.long_jammed_spells, 2);
        let short = format!("{}.", "J".repeat(30));
        assert_eq!(RunRiskCounter::of(&ticks(&[&short])).long_jammed_spells, 0);
    }
}
