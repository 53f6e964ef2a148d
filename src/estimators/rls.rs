//! Recursive least squares with exponential forgetting (paper eqs. 6-7).
//!
//! Minimizes `Σ_s λ^(t−s) (y_s − x_sᵀ θ)²` (the paper's eq. 6 omits the
//! square). The recursion is kept in information form, `R = P⁻¹`:
//!
//! ```text
//! e  = y − xᵀ θ                                   (a-priori residual)
//! R ← λ R + x xᵀ + (1 − λ) R₀
//! θ ← θ + R⁻¹ x e − (1 − λ) R⁻¹ R₀ (θ − θ₀)
//! ```
//!
//! Without the `R₀` terms this is exactly eq. 7 (`P = R⁻¹`, gain
//! `P x / (λ + xᵀPx)` after the `λ` division). `P(0) = I / δ`, i.e. `R(0) = δ I`.
//!
//! Wind-up guard: *stabilized forgetting* (Kulhavý, 1987; Milek & Kraus,
//! 1995). Plain forgetting divides `P` by `λ` every sample, so along any
//! direction the regressors do not excite `P` grows without bound. Here the
//! information that is forgotten is replaced by the prior information
//! `R₀ = δ I` about the nominal `θ₀`, so `R ≥ min(1, …) δ I` and
//! `P ≤ I / δ` for ever, and an unexcited direction relaxes to its nominal
//! value instead of keeping a stale estimate. Bounded-trace forgetting was
//! tried first and rejected: once the bound is hit it stops forgetting in
//! every direction, so an estimate that moved during a fault came back far
//! too slowly.

use nalgebra::{SMatrix, SVector};

use crate::error::{ensure, Error, Result};

/// RLS estimator of `P` parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Rls<const P: usize> {
    theta: SVector<f64, P>,
    theta0: SVector<f64, P>,
    info: SMatrix<f64, P, P>,
    cov: SMatrix<f64, P, P>,
    lambda: f64,
    delta: f64,
    updates: u64,
}

/// What one RLS update saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RlsUpdate {
    /// A-priori residual `y − xᵀθ` before the update.
    pub residual: f64,
    /// `xᵀ P x` before the update, with `P` the covariance after forgetting.
    pub leverage: f64,
}

impl<const P: usize> Rls<P> {
    /// A new estimator starting at (and regularized towards) `theta0` with
    /// `P(0) = I / delta` and forgetting factor `lambda` in `(0, 1]`.
    pub fn new(theta0: SVector<f64, P>, delta: f64, lambda: f64) -> Result<Self> {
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
            theta0.iter().all(|v| v.is_finite()),
            "rls.theta0",
            0,
            "must be finite",
        )?;
        Ok(Self {
            theta: theta0,
            theta0,
            info: SMatrix::identity() * delta,
            cov: SMatrix::identity() / delta,
            lambda,
            delta,
            updates: 0,
        })
    }

    /// Current estimate.
    pub fn theta(&self) -> &SVector<f64, P> {
        &self.theta
    }
    /// Current `P = R⁻¹` (the estimate's covariance is `σ² P` times a factor
    /// depending on `λ`, see the detector).
    pub fn covariance(&self) -> &SMatrix<f64, P, P> {
        &self.cov
    }
    /// Current information matrix `R = P⁻¹`.
    pub fn information(&self) -> &SMatrix<f64, P, P> {
        &self.info
    }
    /// Forgetting factor.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }
    /// Number of updates so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// One update with regressor `x` and observation `y`.
    pub fn update(&mut self, x: &SVector<f64, P>, y: f64) -> Result<RlsUpdate> {
        if !y.is_finite() || x.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "rls regressor",
            });
        }
        let residual = y - x.dot(&self.theta);
        let forget = 1.0 - self.lambda;
        let info = self.info * self.lambda
            + x * x.transpose()
            + SMatrix::<f64, P, P>::identity() * (forget * self.delta);
        let info = (info + info.transpose()) * 0.5;
        // R ≥ δ I (see the module docs), so the inverse exists; nalgebra
        // inverts sizes up to 4 in closed form.
        let cov = info
            .try_inverse()
            .filter(|c| c.iter().all(|v| v.is_finite()))
            .ok_or(Error::NotPositiveDefinite {
                what: "RLS information matrix",
            })?;
        let rhs = x * residual - (self.theta - self.theta0) * (forget * self.delta);
        self.theta += cov * rhs;
        self.info = info;
        self.cov = (cov + cov.transpose()) * 0.5;
        self.updates += 1;
        Ok(RlsUpdate {
            residual,
            leverage: x.dot(&(self.cov * x)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn recovers_parameters_exactly_without_noise() {
        let mut rls = Rls::<2>::new(Vector2::zeros(), 1e-8, 0.98).unwrap();
        for k in 0..200 {
            let x = Vector2::new((k as f64 * 0.3).sin(), 1.0);
            rls.update(&x, 0.7 * x[0] - 0.2).unwrap();
        }
        assert!(
            (rls.theta() - Vector2::new(0.7, -0.2)).abs().max() < 1e-9,
            "{}",
            rls.theta()
        );
    }

    #[test]
    fn without_forgetting_equals_batch_least_squares() {
        // Independent computation: normal equations with the prior δ I at θ0 = 0.
        let mut rls = Rls::<2>::new(Vector2::zeros(), 1e-3, 1.0).unwrap();
        let mut a = Matrix2::identity() * 1e-3;
        let mut b = Vector2::zeros();
        for k in 0..50 {
            let x = Vector2::new((k as f64).cos(), 0.5 + 0.1 * k as f64);
            let y = 0.3 * x[0] + 0.9 * x[1] + 0.01 * (k as f64 * 1.7).sin();
            rls.update(&x, y).unwrap();
            a += x * x.transpose();
            b += x * y;
        }
        let batch = a.try_inverse().unwrap() * b;
        assert!((rls.theta() - batch).abs().max() < 1e-12);
    }

    #[test]
    fn with_noise_the_error_stays_within_its_covariance() {
        // λ = 1: the estimate's covariance is exactly σ² P. Deterministic
        // pseudo-random regressors and Gaussian noise (Box-Muller on an LCG).
        let mut state: u64 = 12345;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let sigma = 0.05;
        let truth = Vector2::new(0.8, -0.3);
        let mut worst: f64 = 0.0;
        for trial in 0..20 {
            let mut rls = Rls::<2>::new(Vector2::zeros(), 1e-9, 1.0).unwrap();
            for _ in 0..500 {
                let x = Vector2::new(2.0 * uniform() - 1.0, 1.0);
                let n =
                    (-2.0 * uniform().ln()).sqrt() * (2.0 * std::f64::consts::PI * uniform()).cos();
                rls.update(&x, x.dot(&truth) + sigma * n).unwrap();
            }
            for i in 0..2 {
                let sd = sigma * rls.covariance()[(i, i)].sqrt();
                worst = worst.max((rls.theta()[i] - truth[i]).abs() / sd);
            }
            assert!(
                worst < 4.5,
                "trial {trial}: error of {worst} standard deviations"
            );
        }
        // and the bound is not vacuous: errors of about one sigma occur
        assert!(worst > 0.5, "{worst}");
    }

    proptest::proptest! {
        #[test]
        fn covariance_is_symmetric_positive_and_bounded(
            lambda in 0.5f64..1.0,
            xs in proptest::collection::vec((-10.0f64..10.0, -10.0f64..10.0, -1.0f64..1.0), 1..200),
        ) {
            let delta = 1e-3;
            let mut rls = Rls::<2>::new(Vector2::zeros(), delta, lambda).unwrap();
            for (a, b, y) in xs {
                rls.update(&Vector2::new(a, b), y).unwrap();
                let p = rls.covariance();
                proptest::prop_assert!((p - p.transpose()).abs().max() <= 1e-9 * p.abs().max());
                let eig = p.symmetric_eigenvalues();
                proptest::prop_assert!(eig.min() > 0.0);
                proptest::prop_assert!(eig.max() <= (1.0 + 1e-9) / delta);
            }
        }
    }

    #[test]
    fn covariance_stays_bounded_and_estimate_relaxes_without_excitation() {
        let mut rls = Rls::<2>::new(Vector2::new(1.0, 0.0), 1e-4, 0.9).unwrap();
        for _ in 0..100 {
            rls.update(&Vector2::new(-0.2, 1.0), 0.0).unwrap();
        }
        for _ in 0..100_000 {
            rls.update(&Vector2::new(0.0, 1.0), 0.0).unwrap();
        }
        let p = rls.covariance();
        assert!(p.symmetric_eigenvalues().max() <= 1e4 * (1.0 + 1e-9), "{p}");
        assert!(p.iter().all(|v| v.is_finite()));
        // the unexcited first parameter went back to its nominal value
        assert!((rls.theta()[0] - 1.0).abs() < 1e-6, "{}", rls.theta());
    }
}
