//! The session's failsafe: when every robot stops, when it resumes, when the run gives up.
//!
//! A command is valid only for the tick whose TickInput it answers, so a robot never applies an
//! old one. Each tick the planner's [`Outcome`] moves the state machine:
//!
//! ```text
//!                 Answered: Apply (resumed after n, when n > 0)
//!             ┌──────────────────────────────────────────────────┐
//!             ▼                                                  │
//!       Commanding ── Refused / Restarted / Missed: Stop ──▶ Stopped { ticks: n, missed: m }
//!                                                               │  Refused:   n + 1, m = 0
//!                                                               │  Restarted: n + 1, m kept
//!                                                               │  Missed:    n + 1, m + 1;
//!                                                               └─ GiveUp when m reaches the limit
//! ```
//!
//! `missed` counts the ticks in a row without any answer (a Nack is an answer, a restart tick
//! neither counts nor breaks the row); `max_missed` of them end the run (0: never). A robot
//! that is jammed loses its own command on top of this (the session's business, not the
//! failsafe's: it stops only that robot and does not count here).

/// How the planner answered a tick, as the failsafe sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// A TickOutput for this tick.
    Answered,
    /// A Nack for this tick.
    Refused,
    /// Nothing within the timeout.
    Missed,
    /// The link closed and the planner was restarted.
    Restarted,
}

/// Where the failsafe stands between ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// The robots apply the planner's commands.
    Commanding,
    /// Every robot has been stopped for `ticks` ticks in a row, the last `missed` of them
    /// without any answer.
    Stopped {
        /// Ticks stopped in a row.
        ticks: u32,
        /// Ticks in a row without any answer.
        missed: u32,
    },
}

/// What the robots do this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Apply the commands. `resumed_after`: the ticks every robot was stopped before this one,
    /// if it was (a `failsafe_resumed` event).
    Apply {
        /// Ticks stopped before this one.
        resumed_after: Option<u32>,
    },
    /// Every robot stops this tick.
    Stop,
    /// `missed` ticks in a row without an answer reached the limit: the run ends.
    GiveUp {
        /// Ticks in a row without an answer.
        missed: u32,
    },
}

/// The failsafe state machine (module docs).
#[derive(Debug, Clone)]
pub struct Failsafe {
    state: State,
    max_missed: u32,
    missed_total: u32,
}

impl Failsafe {
    /// Commanding; `max_missed` ticks in a row without an answer give up (0: never).
    pub fn new(max_missed: u32) -> Failsafe {
        Failsafe {
            state: State::Commanding,
            max_missed,
            missed_total: 0,
        }
    }

    /// The state after the last tick.
    pub fn state(&self) -> State {
        self.state
    }

    /// Ticks without any answer so far (in a row or not).
    pub fn missed_total(&self) -> u32 {
        self.missed_total
    }

    /// One tick's outcome: the new state, and what the robots do.
    pub fn on(&mut self, outcome: Outcome) -> Verdict {
        let (ticks, missed) = match self.state {
            State::Commanding => (0, 0),
            State::Stopped { ticks, missed } => (ticks, missed),
        };
        let stopped = |missed| State::Stopped {
            ticks: ticks.saturating_add(1),
            missed,
        };
        match outcome {
            Outcome::Answered => {
                self.state = State::Commanding;
                Verdict::Apply {
                    resumed_after: (ticks > 0).then_some(ticks),
                }
            }
            Outcome::Refused => {
                self.state = stopped(0);
                Verdict::Stop
            }
            Outcome::Restarted => {
                self.state = stopped(missed);
                Verdict::Stop
            }
            Outcome::Missed => {
                self.missed_total = self.missed_total.saturating_add(1);
                let missed = missed.saturating_add(1);
                self.state = stopped(missed);
                if self.max_missed > 0 && missed >= self.max_missed {
                    Verdict::GiveUp { missed }
                } else {
                    Verdict::Stop
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Outcome::*;

    fn run(f: &mut Failsafe, outcomes: &[Outcome]) -> Vec<Verdict> {
        outcomes.iter().map(|&o| f.on(o)).collect()
    }

    const APPLY: Verdict = Verdict::Apply {
        resumed_after: None,
    };

    #[test]
    fn answers_keep_commanding_and_the_first_answer_after_a_stop_resumes() {
        let mut f = Failsafe::new(3);
        assert_eq!(run(&mut f, &[Answered, Answered]), [APPLY, APPLY]);
        assert_eq!(f.state(), State::Commanding);
        let v = run(&mut f, &[Missed, Refused, Restarted, Answered, Answered]);
        assert_eq!(
            v,
            [
                Verdict::Stop,
                Verdict::Stop,
                Verdict::Stop,
                Verdict::Apply {
                    resumed_after: Some(3)
                },
                APPLY
            ]
        );
        assert_eq!((f.state(), f.missed_total()), (State::Commanding, 1));
    }

    #[test]
    fn missed_ticks_in_a_row_give_up_at_the_limit() {
        let mut f = Failsafe::new(3);
        let v = run(&mut f, &[Missed, Missed, Missed]);
        assert_eq!(
            v,
            [Verdict::Stop, Verdict::Stop, Verdict::GiveUp { missed: 3 }]
        );
        assert_eq!(f.missed_total(), 3);
    }

    #[test]
    fn a_nack_breaks_the_row_and_a_restart_neither_breaks_nor_extends_it() {
        let mut f = Failsafe::new(3);
        run(&mut f, &[Missed, Missed, Refused, Missed, Missed]);
        assert_eq!(
            f.state(),
            State::Stopped {
                ticks: 5,
                missed: 2
            }
        );
        assert_eq!(f.on(Restarted), Verdict::Stop);
        assert_eq!(
            f.state(),
            State::Stopped {
                ticks: 6,
                missed: 2
            }
        );
        assert_eq!(f.on(Missed), Verdict::GiveUp { missed: 3 });
        // An answer also breaks the row.
        let mut f = Failsafe::new(2);
        assert_eq!(
            run(&mut f, &[Missed, Answered, Missed]),
            [
                Verdict::Stop,
                Verdict::Apply {
                    resumed_after: Some(1)
                },
                Verdict::Stop
            ]
        );
    }

    #[test]
    fn a_limit_of_zero_never_gives_up() {
        let mut f = Failsafe::new(0);
        assert!(run(&mut f, &[Missed; 1000])
            .iter()
            .all(|v| *v == Verdict::Stop));
        assert_eq!(
            f.on(Answered),
            Verdict::Apply {
                resumed_after: Some(1000)
            }
        );
    }
}
