//! The solver's scratch buffers: allocated once (inside the [`Solver`](super::Solver)),
//! rewritten by every solve, and never read across solves.

use crate::capacity::MAX_VARS_PHASE1 as NP;
use crate::Real;

use super::iterate::Bounds;
use super::kkt::KktSystem;

/// Every scratch buffer of a solve.
///
/// The Newton system (two packed 33 × 33 matrices, five vectors and the free-variable list),
/// the box (two vectors) and three points: 2·561 + 10·33 scalars and 33 bytes at full
/// capacity.
///
/// `repr(C)` (see [`Iterate`](super::iterate::Iterate)): the box, the trial point and the
/// Newton system's vectors follow the iterate.
#[derive(Clone)]
#[repr(C)]
pub(super) struct Workspace<F: Real> {
    /// This solve's box.
    pub bounds: Bounds<F>,
    /// The line search's trial point z + α·d.
    pub trial: [F; NP],
    /// The condensed Newton system and its factor.
    pub kkt: KktSystem<F>,
    /// The best feasible iterate of phase 2 (lowest f).
    pub best: [F; NP],
    /// Phase 1's proximal centre u₀ (the start).
    pub z_ref: [F; NP],
    /// This solve's [`Settings::fast_warm`](super::Settings::fast_warm): its cone-tip chain
    /// starts with `Rest`
    /// ([`ConeTipStrategy::REST_FIRST`](super::safeguards::ConeTipStrategy::REST_FIRST)) and
    /// its damping relaxes after a step of ¼ or more ([`Damping`](super::safeguards::Damping)).
    pub fast_warm: bool,
}

impl<F: Real> Workspace<F> {
    pub fn new() -> Self {
        let z = [F::zero(); NP];
        Self {
            kkt: KktSystem::new(),
            bounds: Bounds::new(),
            trial: z,
            best: z,
            z_ref: z,
            fast_warm: false,
        }
    }

    /// Back to [`Workspace::new`], in place.
    pub fn reset(&mut self) {
        self.kkt.reset();
        self.bounds.reset();
        self.trial.fill(F::zero());
        self.best.fill(F::zero());
        self.z_ref.fill(F::zero());
        self.fast_warm = false;
    }
}
