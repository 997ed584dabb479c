//! The two safeguards that make the Newton model trustworthy on this problem: the cone-tip
//! strategy for the smoothed norm (eq. 14a's ‖u_i‖) and the Levenberg–Marquardt damping.

use crate::capacity::MAX_VARS_PHASE1 as NP;
use crate::problem::Problem;
use crate::Real;

use super::kkt::KktSystem;

/// What the line search tries, in this order, when the Newton direction reverses some
/// robot's command from outside the smoothed norm's core (it "crosses the cone's tip"): each
/// strategy only if the one before it failed the Armijo test.
///
/// Outside ‖u_i‖ < η the norm √(‖u_i‖² + η²) is nearly a cone with almost no curvature along
/// u_i, so for a robot whose optimum is at rest the exact Newton step jumps across the tip
/// (to the far side, by up to 10³ m/s).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum ConeTipStrategy {
    /// The exact Newton step, at the fraction-to-boundary α (no backtracking).
    Newton,
    /// Those robots come to rest at the tip: d_i = −u_i (tried if it is a descent direction,
    /// at its own fraction-to-boundary α).
    Rest,
    /// The majorised (IRLS) step: the Newton system again with the norm's majoriser
    /// curvature w2·I/n for those robots ([`Problem::cone_tip_correction`]), which cannot
    /// overshoot; handed to the ordinary backtracking.
    Majorise,
}

impl ConeTipStrategy {
    /// The chain, in order.
    pub const CHAIN: [ConeTipStrategy; 3] = [
        ConeTipStrategy::Newton,
        ConeTipStrategy::Rest,
        ConeTipStrategy::Majorise,
    ];
    /// The chain under [`Settings::fast_warm`](super::Settings::fast_warm): rest first.
    ///
    /// A robot whose optimum is at rest and whose command is just outside the core (phase 1
    /// or the last step left it a few η out) sees almost no curvature along its command, so
    /// its exact Newton step jumps across the tip. The whole step may still pass Armijo,
    /// carried by the other robots' progress: then the robot swings from side to side, one
    /// iteration each, until a step fails Armijo and `Rest` lands it at the tip (fig3 under
    /// QEMU, tick 58: two such iterations, the stationarity held at 1.9·10⁻³). Rest first
    /// lands it at once, inside the core, where its Newton step is exact again. It costs a
    /// robot whose optimum is just off the tip a few iterations: at the tip the norm's
    /// curvature w2/η makes its Newton steps out of it short (tick 30: 3·10⁻⁴, 8·10⁻³, then
    /// 5.5·10⁻² m/s). Over fig3's 300 ticks the mean tick is 3.1 % cheaper, the p90 tick 8.7 %
    /// (docs/PERFORMANCE.md); trying both and taking the better was 0.5 % dearer than this,
    /// with 632 B more flash.
    pub const REST_FIRST: [ConeTipStrategy; 3] = [
        ConeTipStrategy::Rest,
        ConeTipStrategy::Newton,
        ConeTipStrategy::Majorise,
    ];
}

/// Whether robot i's step reverses its command from outside the smoothed norm's quadratic
/// core (‖u_i‖ > 10η): there the norm is a cone and an exact Newton step jumps its tip.
/// Inside the core the norm is smooth and crossing zero is an ordinary step.
fn crosses_tip<F: Real>(p: &Problem<F>, z: &[F; NP], dir: &[F; NP], i: usize) -> bool {
    let Some(eta) = p.cone_core() else {
        return false;
    };
    let (a, b) = (2 * i, 2 * i + 1);
    let outside = z[a] * z[a] + z[b] * z[b] > F::lit(100.0) * eta * eta;
    outside && z[a] * (z[a] + dir[a]) + z[b] * (z[b] + dir[b]) < F::zero()
}

/// Whether the direction carries some robot across its cone's tip.
pub(super) fn crosses_cone_tip<F: Real>(p: &Problem<F>, z: &[F; NP], dir: &[F; NP]) -> bool {
    (0..p.n_robots).any(|i| crosses_tip(p, z, dir, i))
}

/// [`ConeTipStrategy::Rest`]: for every robot whose step reverses its command, replace its
/// step by −u_i, the step that brings it to rest at the tip of its norm's cone.
pub(super) fn aim_at_cone_tip<F: Real>(p: &Problem<F>, z: &[F; NP], dir: &mut [F; NP]) {
    for i in 0..p.n_robots {
        let (a, b) = (2 * i, 2 * i + 1);
        if z[a] * (z[a] + dir[a]) + z[b] * (z[b] + dir[b]) < F::zero() {
            dir[a] = -z[a];
            dir[b] = -z[b];
        }
    }
}

/// [`ConeTipStrategy::Majorise`]: every robot whose Newton step (in `kkt.dir`) crosses the
/// tip of the smoothed norm's cone gets the majoriser's curvature in the Newton matrix.
pub(super) fn majorise_cone_tips<F: Real>(p: &Problem<F>, z: &[F; NP], kkt: &mut KktSystem<F>) {
    for i in 0..p.n_robots {
        if crosses_tip(p, z, &kkt.dir, i) {
            let (a, b) = (2 * i, 2 * i + 1);
            let c = p.cone_tip_correction(z, i);
            kkt.hess.add(a, a, c[(0, 0)]);
            kkt.hess.add(b, a, c[(1, 0)]);
            kkt.hess.add(b, b, c[(1, 1)]);
        }
    }
}

/// Levenberg–Marquardt damping: the τ each factorisation starts from. A step that had to be
/// cut below α = ¼ means the quadratic model is poor there (negative curvature of the trace,
/// the norm's cone): the next factorisation starts from τ ≥ 10⁻⁴ × the objective's curvature,
/// ×4 per further short step, ÷10 per full step (0 below 10⁻⁸ × the curvature), as a trust
/// region would.
///
/// With `relax` ([`Settings::fast_warm`](super::Settings::fast_warm): every limits but the
/// paper's) a step of α in [¼, 1) halves τ as well. Without it τ stays where it is after such
/// a step, and a damping grown large in a run of short steps holds every later step at α = ¼
/// (each one passing Armijo only there, so never a full step that would lower it): fig3 seed
/// 195 under QEMU, tick 128, a refinement's phase 1 at τ = 7·10³ for 15 iterations, 3.06 M
/// instructions (docs/PERFORMANCE.md, "The damping relaxed, and the majorised step
/// extrapolated but not kept").
#[derive(Clone, Copy)]
pub(super) struct Damping<F>(F);

impl<F: Real> Damping<F> {
    /// No damping.
    pub fn new() -> Self {
        Self(F::zero())
    }

    /// The τ the next factorisation starts from.
    #[inline(always)]
    pub fn tau(&self) -> F {
        self.0
    }

    /// After a step of length α, at an iterate whose objective curvature is `curvature_scale`;
    /// `relax` as in the type's doc (the solve's `Settings::fast_warm`).
    pub fn after_step(&mut self, alpha: F, curvature_scale: F, relax: bool) {
        if alpha < F::lit(0.25) {
            let floor = F::lit(1e-4) * curvature_scale;
            self.0 = (self.0 * F::lit(4.0)).fmax(floor);
            return;
        }
        let full = alpha == F::one();
        if full || relax {
            self.0 /= F::lit(if full { 10.0 } else { 2.0 });
            if self.0 < F::lit(1e-8) * curvature_scale {
                self.0 = F::zero();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Damping;

    /// A run of short steps grows τ; a step of ¼ then lowers it only under `relax`, and a full
    /// step lowers it tenfold either way.
    // The values are the rule's own products of the same τ, compared bit for bit.
    #[test]
    #[allow(clippy::float_cmp)]
    fn the_damping_relaxes_after_a_quarter_step_only_when_asked() {
        for relax in [false, true] {
            let mut d = Damping::<f64>::new();
            d.after_step(0.01, 1.0, relax);
            assert_eq!(d.tau(), 1e-4);
            d.after_step(0.01, 1.0, relax);
            assert_eq!(d.tau(), 4e-4);
            d.after_step(0.25, 1.0, relax);
            assert_eq!(d.tau(), if relax { 2e-4 } else { 4e-4 }, "relax {relax}");
            let before = d.tau();
            d.after_step(1.0, 1.0, relax);
            assert_eq!(d.tau(), before / 10.0);
            // Below 10⁻⁸ × the curvature it is dropped.
            for _ in 0..8 {
                d.after_step(1.0, 1.0, relax);
            }
            assert_eq!(d.tau(), 0.0);
        }
    }
}
