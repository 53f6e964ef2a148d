//! Recursive least squares with exponential forgetting (paper eqs. 6-7).
//!
//! Minimizes `Σ_s λ^(t−s) (y_s − x_sᵀ θ)²` (the paper's eq. 6 omits the square)
//! with the recursion of eq. 7:
//!
//! ```text
//! e  = y − xᵀ θ                 (a-priori residual)
//! k  = P x / (λ + xᵀ P x)
//! θ ← θ + k e
//! P ← (P − k xᵀ P) / λ_eff
//! ```
//!
//! `P(0) = I / δ`. Wind-up guard: *bounded-trace forgetting*. Under poor
//! excitation the division by `λ` inflates `P` without bound; here the
//! effective factor is `λ_eff = min(1, max(λ, tr(P − k xᵀP) / tr_max))`, so forgetting
//! stops while the trace would exceed `tr_max` and `tr(P) <= max(tr_max,
//! tr P(0))` always (Salgado, Goodwin & Middleton, 1988).

use nalgebra::{SMatrix, SVector};

use crate::error::{ensure, Error, Result};

/// RLS estimator of `P` parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Rls<const P: usize> {
    theta: SVector<f64, P>,
    p: SMatrix<f64, P, P>,
    lambda: f64,
    trace_max: f64,
    updates: u64,
}

/// What one RLS update saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RlsUpdate {
    /// A-priori residual `y − xᵀθ` before the update.
    pub residual: f64,
    /// `xᵀ P x` before the update (the residual's variance is `σ²(1 + xᵀPx)`).
    pub leverage: f64,
}

impl<const P: usize> Rls<P> {
    /// A new estimator starting at `theta0` with `P(0) = I / delta`,
    /// forgetting factor `lambda` in `(0, 1]` and trace bound `trace_max`.
    pub fn new(theta0: SVector<f64, P>, delta: f64, lambda: f64, trace_max: f64) -> Result<Self> {
        ensure(
            delta.is_finite() && delta > 0.0,
            "rls.delta",
            0,
            "must be positive",
        )?;
        ensure(
            lambda.is_finite() && lambda > 0.0 && lambda <= 1.0,
            "forgetting_factor",
            0,
            "must be in (0, 1]",
        )?;
        ensure(
            trace_max.is_finite() && trace_max > 0.0,
            "rls.trace_max",
            0,
            "must be positive",
        )?;
        ensure(
            theta0.iter().all(|v| v.is_finite()),
            "rls.theta0",
            0,
            "must be finite",
        )?;
        Ok(Self {
            theta: theta0,
            p: SMatrix::identity() / delta,
            lambda,
            trace_max,
            updates: 0,
        })
    }

    /// Current estimate.
    pub fn theta(&self) -> &SVector<f64, P> {
        &self.theta
    }
    /// Current `P` (the estimate's covariance is `σ² P` times a factor
    /// depending on `λ`, see the detector).
    pub fn covariance(&self) -> &SMatrix<f64, P, P> {
        &self.p
    }
    /// Forgetting factor.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }
    /// Number of updates so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// One update with regressor `x` and observation `y` (eq. 7).
    pub fn update(&mut self, x: &SVector<f64, P>, y: f64) -> Result<RlsUpdate> {
        if !y.is_finite() || x.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "rls regressor",
            });
        }
        let px = self.p * x;
        let leverage = x.dot(&px);
        let residual = y - x.dot(&self.theta);
        let k = px / (self.lambda + leverage);
        self.theta += k * residual;
        let mut p = self.p - k * px.transpose();
        p = (p + p.transpose()) * 0.5;
        let lambda_eff = self.lambda.max(p.trace() / self.trace_max).min(1.0);
        self.p = p / lambda_eff;
        self.updates += 1;
        Ok(RlsUpdate { residual, leverage })
    }

    /// Restarts at `theta` with `P = I / delta`.
    pub fn reset(&mut self, theta: SVector<f64, P>, delta: f64) {
        self.theta = theta;
        self.p = SMatrix::identity() / delta;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn recovers_parameters_exactly_without_noise() {
        let mut rls = Rls::<2>::new(Vector2::zeros(), 1e-8, 0.98, 1e12).unwrap();
        for k in 0..200 {
            let x = Vector2::new((k as f64 * 0.3).sin(), 1.0);
            rls.update(&x, 0.7 * x[0] - 0.2).unwrap();
        }
        assert!((rls.theta() - Vector2::new(0.7, -0.2)).abs().max() < 1e-10);
    }

    #[test]
    fn trace_stays_bounded_without_excitation() {
        let mut rls = Rls::<2>::new(Vector2::zeros(), 1.0, 0.9, 50.0).unwrap();
        for _ in 0..100_000 {
            rls.update(&Vector2::new(0.0, 1.0), 0.0).unwrap();
        }
        assert!(
            rls.covariance().trace() <= 50.0 + 1e-9,
            "{}",
            rls.covariance().trace()
        );
        assert!(rls.covariance().iter().all(|v| v.is_finite()));
    }
}
