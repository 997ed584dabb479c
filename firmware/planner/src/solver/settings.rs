//! The solver's settings, and the one check of them.

use crate::Real;

use super::budget::WorkBudget;

/// Solver settings.
///
/// The solver assumes them valid ([`Settings::validate`]); the planner's are checked once, by
/// `Config::validate` (tolerance and iteration cap) when the Config is applied, and the μ₀ are
/// the defaults. Debug builds assert the check on every solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings<F> {
    /// KKT-residual tolerance.
    pub tolerance: F,
    /// Newton-iteration cap per solve.
    pub max_iterations: u16,
    /// Initial barrier parameter μ₀ of a cold start.
    pub mu_init: F,
    /// μ₀ of a warm start ([`Solver::solve_warm`](super::Solver::solve_warm)), where the
    /// previous solution and its multipliers are close to the new optimum.
    pub mu_warm: F,
    /// [`Solver::solve`](super::Solver::solve) tries a second start when a robot ends at rest
    /// (see there). Off by default; `host solve` turns it on. At most triples the work of a
    /// cold solve.
    pub second_start: bool,
    /// Safe constraint screening ([`crate::screening`]): phase 2 leaves out every constraint
    /// that cannot become active anywhere in the tick's reachable set. The solution of the
    /// problem is unchanged (the dropped constraints' multipliers are 0 at every KKT point);
    /// the iterates move by the dropped barrier terms. On by default; the planner turns it off
    /// under the paper's robot limits ([`crate::model::RobotLimits::is_paper`]).
    pub screening: bool,
    /// The warm-tick rules of issue #15 (docs/PERFORMANCE.md, "Where a warm tick's iterations
    /// go"): after phase 1 on a warm tick, phase 2 starts from μ₀ = `mu_warm`/10 instead of
    /// `mu_init`, and phase 1 itself starts nearer (s = 10⁻² − min g, μ₀ = `mu_warm`); a
    /// [`Solver::solve_warm`](super::Solver::solve_warm) whose previous solve did not end
    /// `Solved` (the tick after an `Infeasible` one, a round of `crate::infeasible::refine`)
    /// starts the same way from the previous commands, with central multipliers
    /// (`warm::Start::near`; docs/PERFORMANCE.md, "The start of a tick, and the floor rules under
    /// every formulation"); and, in
    /// f32 only (an f64 solve can still make progress there), phase 1 converges to 10⁻⁴
    /// instead of 10⁻⁶ (the least violation of an infeasible tick, which
    /// `crate::infeasible::refine` takes to 10⁻⁴ anyway). Off by default; the planner and
    /// `host solve` turn it on under every limits but the paper's
    /// ([`crate::model::RobotLimits::is_paper`]).
    pub fast_warm: bool,
    /// The floor rules. In any arithmetic: a solve whose line search has to cut the step
    /// below α = 1/16 while the KKT residual (at μ = 0) is ≤ 10·`tolerance` ends `Solved`
    /// there (its `kkt_residual` reported as it is). In an arithmetic as coarse as f32's
    /// only: three such short steps in a row otherwise end it `Stalled`, and μ-subproblems
    /// whose residual stops falling lower μ (the stagnation rule). They meet the arithmetic's
    /// floor: in f32 a complementarity product λ_k·g_k that the noise of g_k keeps at
    /// 1–2·10⁻⁶, or a stationarity the ill-conditioned Newton system cannot resolve, and in
    /// f64 a KKT residual held at 1.04–1.27·10⁻⁸ against a tolerance of 10⁻⁸, otherwise run
    /// the solve to its iteration cap (or its work budget), every iteration with a dozen
    /// rejected trial points. (The stall in f64 stopped an instance of the IPOPT check 4.7·10⁻⁶
    /// above IPOPT: f32 only.) Off by default; the planner turns them on under every
    /// formulation in f32 (the MCU), and in f64 (and `host solve`) under every limits but the
    /// paper's, whose f64 path the experiments reproduce (docs/PERFORMANCE.md, "The start of a
    /// tick, and the floor rules under every formulation").
    pub floor_rules: bool,
    /// The work budget of each solve ([`WorkBudget`]; [`Solver::solve`](super::Solver::solve)'s
    /// second start gives each of its solves this budget). Default: unlimited.
    pub work_budget: WorkBudget,
}

impl<F: Real> Default for Settings<F> {
    fn default() -> Self {
        Self {
            tolerance: F::default_tolerance(),
            max_iterations: 50,
            mu_init: F::lit(1e-1),
            mu_warm: F::lit(1e-3),
            second_start: false,
            screening: true,
            fast_warm: false,
            floor_rules: false,
            work_budget: WorkBudget::UNLIMITED,
        }
    }
}

/// A setting the solver cannot work with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SettingsError {
    /// `tolerance` is not finite and positive.
    Tolerance,
    /// `mu_init` or `mu_warm` is not finite and positive.
    Mu,
}

impl core::fmt::Display for SettingsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SettingsError::Tolerance => "solver tolerance: not finite and positive",
            SettingsError::Mu => "solver mu_init or mu_warm: not finite and positive",
        })
    }
}

impl core::error::Error for SettingsError {}

impl<F: Real> Settings<F> {
    /// Checks what the solver assumes: a finite positive tolerance (μ ends at a tenth of it)
    /// and finite positive μ₀. Any iteration cap is valid (0 returns the start as
    /// `IterationLimit`).
    pub fn validate(&self) -> Result<(), SettingsError> {
        let positive = |x: F| x.finite() && x > F::zero();
        if !positive(self.tolerance) {
            return Err(SettingsError::Tolerance);
        }
        if !positive(self.mu_init) || !positive(self.mu_warm) {
            return Err(SettingsError::Mu);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_bad_values_are_named() {
        assert_eq!(Settings::<f64>::default().validate(), Ok(()));
        assert_eq!(Settings::<f32>::default().validate(), Ok(()));
        let bad_tol = Settings {
            tolerance: f64::NAN,
            ..Settings::default()
        };
        assert_eq!(bad_tol.validate(), Err(SettingsError::Tolerance));
        let bad_mu = Settings {
            mu_warm: 0.0f32,
            ..Settings::default()
        };
        assert_eq!(bad_mu.validate(), Err(SettingsError::Mu));
    }
}
