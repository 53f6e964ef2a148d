//! Extended Kalman filter (paper eqs. 8-9, the method docs: Step 2).
//!
//! Dimensions follow one convention: `SS` state size, `OS` observation size.
//! The prediction is supplied by the caller's model (state propagated over one
//! sample and its discrete Jacobian `F`); the update is the Joseph form
//!
//! ```text
//! r = z − h(x⁻)                       innovation (eq. 22)
//! S = H P⁻ Hᵀ + R                     innovation covariance
//! L = P⁻ Hᵀ S⁻¹                       gain (S by Cholesky; failure is an error)
//! x⁺ = x⁻ + L r
//! P⁺ = (I − L H) P⁻ (I − L H)ᵀ + L R Lᵀ, symmetrized
//! ```
//!
//! and every update returns `r`, `S` and the Gaussian log-likelihood
//! `ln N(r; 0, S) = −½ (rᵀ S⁻¹ r + ln|S| + m ln 2π)` (eqs. 20-21 with the
//! constant `(2π)^(m/2)` corrected).

use nalgebra::{SMatrix, SVector};

use super::lanes;
use super::real::{self, Real, LN_2PI};
use crate::error::{Error, Result};

/// State estimate and covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct Ekf<const SS: usize, const OS: usize> {
    /// State estimate.
    pub x: SVector<Real, SS>,
    /// State covariance.
    pub p: SMatrix<Real, SS, SS>,
}

/// What one measurement update saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation<const OS: usize> {
    /// `z − h(x⁻)`.
    pub residual: SVector<Real, OS>,
    /// `H P⁻ Hᵀ + R`.
    pub covariance: SMatrix<Real, OS, OS>,
    /// `ln N(r; 0, S)`.
    pub log_likelihood: Real,
}

impl<const SS: usize, const OS: usize> Ekf<SS, OS> {
    /// A filter at `x` with covariance `p`.
    pub fn new(x: SVector<Real, SS>, p: SMatrix<Real, SS, SS>) -> Self {
        Self { x, p }
    }

    /// Time update: `x ← x_next`, `P ← F P Fᵀ + Q` (eq. 8), symmetrized.
    pub fn predict(
        &mut self,
        x_next: SVector<Real, SS>,
        f: &SMatrix<Real, SS, SS>,
        q: &SMatrix<Real, SS, SS>,
    ) {
        self.x = x_next;
        let p = f * self.p * f.transpose() + q;
        self.p = (p + p.transpose()) * 0.5;
    }

    /// Time update with a diagonal process noise `Q = diag(q)`.
    pub fn predict_diagonal(
        &mut self,
        x_next: SVector<Real, SS>,
        f: &SMatrix<Real, SS, SS>,
        q: &SVector<Real, SS>,
    ) {
        self.x = x_next;
        let fp = f * self.p;
        lanes::set_fpft(
            &mut self.p.data.0,
            &fp.data.0,
            &f.data.0,
            &q.data.0[0],
            false,
        );
    }

    /// [`Self::predict_diagonal`] for an augmented state whose last
    /// component is constant: `F`'s last row is `e_last` (checked in debug
    /// builds), so `F P`'s last row is `P`'s and `(F P) Fᵀ`'s last column
    /// is `F P`'s.
    pub fn predict_augmented(
        &mut self,
        x_next: SVector<Real, SS>,
        f: &SMatrix<Real, SS, SS>,
        q: &SVector<Real, SS>,
    ) {
        debug_assert!((0..SS).all(|j| f[(SS - 1, j)] == if j == SS - 1 { 1.0 } else { 0.0 }));
        self.x = x_next;
        lanes::predict_augmented(&mut self.p.data.0, &f.data.0, &q.data.0[0]);
    }

    /// Measurement update when the observation is the first `OS` states,
    /// `h(x) = [I 0] x`, with independent noise `R = diag(r)`: the `OS`
    /// measurements are processed one after the other (sequential
    /// processing), which with a diagonal `R` is the same update as the
    /// batch one of [`Self::update`] (tested) without forming, factorizing
    /// or inverting `S`. Each scalar update is `P ← P − P eᵢ eᵢᵀ P / sᵢ`,
    /// what the Joseph form reduces to at the optimal gain, computed on the
    /// upper triangle and mirrored so `P` stays exactly symmetric. The
    /// log-likelihood is the sum of the scalar ones (the joint Gaussian
    /// factorizes into the sequential conditionals), with one `log` of the
    /// product of the scalar variances.
    pub fn update_leading(
        &mut self,
        z: &SVector<Real, OS>,
        r: &SVector<Real, OS>,
    ) -> Result<Innovation<OS>> {
        let residual = z - self.x.fixed_rows::<OS>(0);
        let mut covariance = self.p.fixed_view::<OS, OS>(0, 0).into_owned();
        for i in 0..OS {
            covariance[(i, i)] += r[i];
        }
        let log_likelihood = self.update_leading_likelihood(z, r)?;
        Ok(Innovation {
            residual,
            covariance,
            log_likelihood,
        })
    }

    /// [`Self::update_leading`] returning only the log-likelihood (what a
    /// bank needs): the same update without copying out `r` and `S`.
    pub fn update_leading_likelihood(
        &mut self,
        z: &SVector<Real, OS>,
        r: &SVector<Real, OS>,
    ) -> Result<Real> {
        let u = lanes::update_leading(
            &mut self.x.data.0[0],
            &mut self.p.data.0,
            &z.data.0[0],
            &r.data.0[0],
        );
        Self::outcome(&u)?;
        Ok(u.log_likelihood)
    }

    /// The error of an update that failed (one lane's masks).
    fn outcome(u: &lanes::Update<Real>) -> Result<()> {
        if u.innovation_ok == 0 {
            return Err(Error::NotPositiveDefinite {
                what: "innovation covariance",
            });
        }
        if u.state_ok == 0 {
            return Err(Error::NotPositiveDefinite {
                what: "state covariance",
            });
        }
        Ok(())
    }

    fn check_finite(&self) -> Result<()> {
        if lanes::state_ok(&self.x.data.0[0], &self.p.data.0) == 0 {
            return Err(Error::NotPositiveDefinite {
                what: "state covariance",
            });
        }
        Ok(())
    }

    fn finish(
        &self,
        residual: SVector<Real, OS>,
        s: SMatrix<Real, OS, OS>,
        chol: &nalgebra::Cholesky<Real, nalgebra::Const<OS>>,
    ) -> Result<Innovation<OS>> {
        self.check_finite()?;
        let l = chol.l();
        let white = l.solve_lower_triangular(&residual).unwrap_or(residual);
        Ok(Innovation {
            residual,
            covariance: s,
            log_likelihood: log_likelihood(&l, &white),
        })
    }

    /// Measurement update with predicted observation `z_pred = h(x⁻)` and
    /// observation Jacobian `h` (eq. 9, Joseph form).
    pub fn update(
        &mut self,
        z: &SVector<Real, OS>,
        z_pred: &SVector<Real, OS>,
        h: &SMatrix<Real, OS, SS>,
        r: &SMatrix<Real, OS, OS>,
    ) -> Result<Innovation<OS>> {
        let residual = z - z_pred;
        let hp = h * self.p;
        let s = hp * h.transpose() + r;
        let s = (s + s.transpose()) * 0.5;
        let chol = s.cholesky().ok_or(Error::NotPositiveDefinite {
            what: "innovation covariance",
        })?;
        // L = P Hᵀ S⁻¹  <=>  Lᵀ = S⁻¹ (H P)
        let gain = chol.solve(&hp).transpose();
        self.x += gain * residual;
        let i_lh = SMatrix::<Real, SS, SS>::identity() - gain * h;
        let p = i_lh * self.p * i_lh.transpose() + gain * r * gain.transpose();
        self.p = (p + p.transpose()) * 0.5;
        self.finish(residual, s, &chol)
    }
}

/// `ln N(r; 0, S)` from the lower Cholesky factor `L` of `S` and the
/// whitened residual `L⁻¹ r`: one `log` of the product of `L`'s diagonal.
fn log_likelihood<const OS: usize>(l: &SMatrix<Real, OS, OS>, white: &SVector<Real, OS>) -> Real {
    let mut det = 1.0;
    for i in 0..OS {
        det *= l[(i, i)];
    }
    let log_det = 2.0 * real::ln(det);
    -0.5 * (white.norm_squared() + log_det + OS as Real * LN_2PI)
}

#[cfg(all(test, not(feature = "f32-filters")))]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

    /// A textbook Kalman filter in the conventional form, written separately.
    fn kalman(
        x: &mut Vector3<f64>,
        p: &mut Matrix3<f64>,
        f: &Matrix3<f64>,
        q: &Matrix3<f64>,
        h: &SMatrix<f64, 2, 3>,
        r: &Matrix2<f64>,
        z: &Vector2<f64>,
    ) -> f64 {
        *x = f * *x;
        *p = f * *p * f.transpose() + q;
        let s = h * *p * h.transpose() + r;
        let s_inv = s.try_inverse().unwrap();
        let k = *p * h.transpose() * s_inv;
        let y = z - h * *x;
        *x += k * y;
        *p = (Matrix3::identity() - k * h) * *p;
        let quad = (y.transpose() * s_inv * y)[0];
        -0.5 * (quad + s.determinant().ln() + 2.0 * (2.0 * std::f64::consts::PI).ln())
    }

    #[test]
    fn on_a_linear_system_equals_the_kalman_filter() {
        let f = Matrix3::new(1.0, 0.1, 0.005, 0.0, 1.0, 0.1, 0.0, 0.0, 1.0);
        let q = Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-5, 1e-4));
        let h = SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let r = Matrix2::new(0.04, 0.0, 0.0, 0.01);
        let mut ekf = Ekf::<3, 2>::new(Vector3::new(1.0, 0.0, 0.0), Matrix3::identity());
        let (mut x, mut p) = (ekf.x, ekf.p);
        for k in 0..500 {
            let t = k as f64 * 0.1;
            let z = Vector2::new(t.sin(), (0.3 * t).cos());
            let ll = kalman(&mut x, &mut p, &f, &q, &h, &r, &z);
            let xn = f * ekf.x;
            ekf.predict(xn, &f, &q);
            let inn = ekf.update(&z, &(h * ekf.x), &h, &r).unwrap();
            assert!((ekf.x - x).abs().max() < 1e-10, "step {k}");
            assert!((ekf.p - p).abs().max() < 1e-10, "step {k}");
            assert!((inn.log_likelihood - ll).abs() < 1e-9, "step {k}");
        }
    }

    #[test]
    fn leading_update_equals_the_general_update() {
        let h = SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let r = Vector2::new(0.04, 0.01);
        let p0 = Matrix3::new(2.0, 0.3, 0.1, 0.3, 1.0, -0.2, 0.1, -0.2, 0.5);
        let mut a = Ekf::<3, 2>::new(Vector3::new(1.0, 2.0, 3.0), p0);
        let mut b = a.clone();
        let z = Vector2::new(1.3, 1.7);
        let ia = a
            .update(&z, &(h * a.x), &h, &Matrix2::from_diagonal(&r))
            .unwrap();
        let ib = b.update_leading(&z, &r).unwrap();
        assert!((a.x - b.x).abs().max() < 1e-14);
        assert!((a.p - b.p).abs().max() < 1e-14);
        assert!((ia.log_likelihood - ib.log_likelihood).abs() < 1e-13);
        let f = Matrix3::new(1.0, 0.1, 0.0, 0.0, 1.0, 0.1, 0.0, 0.0, 1.0);
        let q = Vector3::new(1e-3, 2e-3, 3e-3);
        a.predict(f * a.x, &f, &Matrix3::from_diagonal(&q));
        b.predict_diagonal(f * b.x, &f, &q);
        assert!((a.p - b.p).abs().max() < 1e-14);
        // the augmented form, for an F whose last row is e_last
        let f = Matrix3::new(1.0, 0.1, 0.3, -0.2, 1.0, 0.1, 0.0, 0.0, 1.0);
        let mut c = b.clone();
        b.predict_diagonal(f * b.x, &f, &q);
        c.predict_augmented(f * c.x, &f, &q);
        assert!((b.p - c.p).abs().max() < 1e-14 && b.x == c.x);
    }

    #[test]
    fn indefinite_innovation_covariance_is_an_error_not_a_panic() {
        let mut ekf = Ekf::<3, 2>::new(Vector3::zeros(), Matrix3::zeros());
        let h = SMatrix::<f64, 2, 3>::zeros();
        let r = Matrix2::new(-1.0, 0.0, 0.0, 1.0);
        let e = ekf
            .update(&Vector2::zeros(), &Vector2::zeros(), &h, &r)
            .unwrap_err();
        assert_eq!(
            e,
            Error::NotPositiveDefinite {
                what: "innovation covariance"
            }
        );
    }
}
