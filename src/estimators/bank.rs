//! A bank of augmented EKFs with Bayesian hypothesis testing (paper
//! eqs. 18-22, the method docs: Step 2).
//!
//! Each filter `i` assumes one [`Hypothesis`]. After every measurement
//!
//! ```text
//! ln p_i ← ln p_i + ln N(r_i; 0, Σ_i)          (eqs. 19-21, log domain)
//! p_i    ← exp(ln p_i − logsumexp_j ln p_j)     (normalization)
//! p_i    ← ε + (1 − H ε) p_i                    (floor ε: a hypothesis can recover)
//! ```
//!
//! and the fused state is `x̂ = Σ p_i x̂_i` over the common states `[ω, W]`
//! (eq. 18; the augmented parameters mean different things and are reported
//! per filter). Priors are uniform, `p_i(0) = 1 / H`.

use nalgebra::{SMatrix, SVector};

use super::ekf::Ekf;
#[cfg(all(feature = "std", not(feature = "f32-filters"), target_arch = "x86_64"))]
use super::lanes::Avx;
#[cfg(all(feature = "std", not(feature = "f32-filters")))]
use super::lanes::Vector;
#[cfg(feature = "std")]
use super::lanes::{self, fill, Lanes4, Mat, Pack, Update, LANES};
use super::model::{assert_obs, assert_sizes, FilterModel, Hypothesis, Propagation};
#[cfg(all(feature = "std", not(feature = "f32-filters")))]
use super::pack_model::PackModel;
use super::real::{self, real, wide, Real};
use crate::error::{ensure, Result};
use crate::models::{Spacecraft, WheelHealth, CAUSE_COUNT, CAUSE_TABLE};

/// Per-hypothesis values of the augmented parameter's tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterTuning {
    /// One value per cause, in [`CAUSE_TABLE`] order (units of the
    /// internal parameter: the `K` ratio, `b` N m s/rad, `c` and bias N m).
    pub cause: [f64; CAUSE_COUNT],
    /// EMMAE's delivered torque `δ`, N m.
    pub delivered_torque: f64,
}

impl ParameterTuning {
    fn get(&self, h: &Hypothesis) -> f64 {
        match h {
            Hypothesis::NoFault => 0.0,
            Hypothesis::DeliveredTorque { .. } => self.delivered_torque,
            Hypothesis::Cause { cause, .. } => self.cause[cause.index()],
        }
    }

    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.cause.iter().copied().chain([self.delivered_torque])
    }
}

/// Tuning of the filters of a bank. Noise densities are per `√s`, so the
/// discrete process noise over a sample `dt` is `σ² dt` (scaled by inertia
/// for torques).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BankConfig {
    /// Unmodelled torque on the body (disturbances, inertia error), N m/√s.
    pub body_torque_noise: f64,
    /// Unmodelled torque on each wheel (friction-model error), N m/√s.
    pub wheel_torque_noise: f64,
    /// Random-walk density of each augmented parameter, unit/√s.
    pub parameter_noise: ParameterTuning,
    /// Prior standard deviation of each augmented parameter when a filter starts.
    pub parameter_prior: ParameterTuning,
    /// Lower bound on every hypothesis probability.
    pub probability_floor: f64,
    /// How the filters predict over a sample: 0, one step of the linearized
    /// model; 1 to 100, RK4 in that many sub-steps (see
    /// [`FilterModel::propagate`](super::model::FilterModel::propagate)).
    pub substeps: u32,
}

impl Default for BankConfig {
    fn default() -> Self {
        Self {
            body_torque_noise: 2e-3,
            wheel_torque_noise: 1e-3,
            parameter_noise: ParameterTuning {
                cause: CAUSE_TABLE.map(|c| c.process_noise),
                delivered_torque: 2e-2,
            },
            parameter_prior: ParameterTuning {
                cause: CAUSE_TABLE.map(|c| c.prior_std),
                delivered_torque: 0.1,
            },
            probability_floor: 1e-4,
            substeps: 0,
        }
    }
}

impl BankConfig {
    /// Checks every value.
    pub fn validate(&self, hypotheses: usize) -> Result<()> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        ensure(
            nonneg(self.body_torque_noise),
            "body_torque_noise",
            0,
            "must be non-negative",
        )?;
        ensure(
            nonneg(self.wheel_torque_noise),
            "wheel_torque_noise",
            0,
            "must be non-negative",
        )?;
        for v in self.parameter_noise.values() {
            ensure(nonneg(v), "parameter_noise", 0, "must be non-negative")?;
        }
        for v in self.parameter_prior.values() {
            ensure(pos(v), "parameter_prior", 0, "must be positive")?;
        }
        ensure(
            self.probability_floor.is_finite()
                && self.probability_floor >= 0.0
                && self.probability_floor * (hypotheses as f64) < 1.0,
            "probability_floor",
            0,
            "must be in [0, 1 / number of hypotheses)",
        )?;
        ensure(
            self.substeps <= 100,
            "substeps",
            0,
            "must be 0 (the linearized step) or 1 to 100 (RK4)",
        )
    }
}

/// Filters at or below this multiple of the floor restart from the best one.
const RESTART_FACTOR: Real = 2.0;

/// `H` filters over state size `SS` and observation size `OS`.
#[derive(Debug, Clone, PartialEq)]
pub struct Bank<const SS: usize, const OS: usize, const H: usize> {
    hypotheses: [Hypothesis; H],
    filters: [Ekf<SS, OS>; H],
    /// Process noise per sample: the body and wheel entries, common to
    /// every filter, and each filter's parameter entry (kept apart: a
    /// small processor holds a bank per wheel).
    q_common: SVector<Real, SS>,
    q_parameter: [Real; H],
    prob: [Real; H],
    log_likelihood: [Real; H],
    floor: Real,
    substeps: u32,
}

impl<const SS: usize, const OS: usize, const H: usize> Bank<SS, OS, H> {
    /// A bank started at the measured state `z0 = [gyro, tachometers]`, each
    /// filter's parameter at its nominal value with the prior spread of `cfg`.
    /// `r`: the measurements' noise variances (`diag R`).
    pub fn new<const N: usize>(
        sc: &Spacecraft<N>,
        cfg: &BankConfig,
        hypotheses: [Hypothesis; H],
        z0: &SVector<f64, OS>,
        r: &SVector<f64, OS>,
        dt: f64,
    ) -> Self {
        let mut bank = Self::dormant();
        bank.start(sc, cfg, hypotheses, z0, r, dt);
        bank
    }

    /// A bank that has not started: every filter at zero, the hypotheses
    /// "no fault". [`Self::start`] starts it in place.
    pub fn dormant() -> Self {
        Self {
            hypotheses: [Hypothesis::NoFault; H],
            filters: core::array::from_fn(|_| Ekf::new(SVector::zeros(), SMatrix::zeros())),
            q_common: SVector::zeros(),
            q_parameter: [0.0; H],
            prob: [1.0 / H as Real; H],
            log_likelihood: [0.0; H],
            floor: 0.0,
            substeps: 0,
        }
    }

    /// (Re)starts the bank in place, as [`Self::new`] makes it: no
    /// temporary bank is built (on a small processor a bank is kilobytes of
    /// stack).
    pub fn start<const N: usize>(
        &mut self,
        sc: &Spacecraft<N>,
        cfg: &BankConfig,
        hypotheses: [Hypothesis; H],
        z0: &SVector<f64, OS>,
        r: &SVector<f64, OS>,
        dt: f64,
    ) {
        assert_sizes::<N, SS>();
        assert_obs::<N, OS>();
        let mut q_common = SVector::<Real, SS>::zeros();
        let j = sc.inertia().diagonal();
        for i in 0..3 {
            q_common[i] = real(cfg.body_torque_noise * cfg.body_torque_noise * dt / (j[i] * j[i]));
        }
        for (i, p) in sc.wheels().iter().enumerate() {
            q_common[3 + i] = real(
                cfg.wheel_torque_noise * cfg.wheel_torque_noise * dt / (p.inertia * p.inertia),
            );
        }
        self.hypotheses = hypotheses;
        for k in 0..H {
            let h = &hypotheses[k];
            let f = &mut self.filters[k];
            f.x.fill(0.0);
            f.x.fixed_rows_mut::<OS>(0).copy_from(&z0.cast());
            f.x[SS - 1] = real(h.nominal_parameter(sc));
            f.p.fill(0.0);
            for i in 0..OS {
                f.p[(i, i)] = real(r[i]);
            }
            if !matches!(h, Hypothesis::NoFault) {
                let s = cfg.parameter_prior.get(h);
                f.p[(SS - 1, SS - 1)] = real(s * s);
            }
            let s = cfg.parameter_noise.get(h);
            self.q_parameter[k] = real(s * s * dt);
            self.prob[k] = 1.0 / H as Real;
            self.log_likelihood[k] = 0.0;
        }
        self.q_common = q_common;
        self.floor = real(cfg.probability_floor);
        self.substeps = cfg.substeps;
    }

    /// One sample: predict every filter with the commands `u` held over `dt`,
    /// then (if `z` is given) update and reweigh. `base` is the health assumed
    /// for wheels a hypothesis does not estimate.
    pub fn step<const N: usize>(
        &mut self,
        sc: &Spacecraft<N>,
        base: &[WheelHealth; N],
        u: &SVector<f64, N>,
        dt: f64,
        z: Option<&SVector<f64, OS>>,
        r: &SVector<f64, OS>,
    ) -> Result<()> {
        self.step_on(Path::DEFAULT, sc, base, u, dt, z, r)
    }

    /// [`Self::step`] on a chosen [`Path`] (the same results on each).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step_on<const N: usize>(
        &mut self,
        path: Path,
        sc: &Spacecraft<N>,
        base: &[WheelHealth; N],
        u: &SVector<f64, N>,
        dt: f64,
        z: Option<&SVector<f64, OS>>,
        r: &SVector<f64, OS>,
    ) -> Result<()> {
        let r_diag: SVector<Real, OS> = r.cast();
        let u: SVector<Real, N> = u.cast();
        let z: Option<SVector<Real, OS>> = z.map(|z| z.cast());
        let s = Inputs {
            sc,
            base,
            u: &u,
            dt: real(dt),
            z: z.as_ref(),
            r: &r_diag,
        };
        match path {
            #[cfg(feature = "std")]
            Path::Portable => self.step_filters_packed(&s, path)?,
            #[cfg(feature = "std")]
            Path::Best if avx2() => self.step_filters_packed(&s, path)?,
            _ => self.step_filters(&s)?,
        }
        if z.is_some() {
            self.reweigh();
            self.restart_losers();
        }
        Ok(())
    }

    /// Process noise of filter `k`: the common states' and its parameter's.
    fn q(&self, k: usize) -> SVector<Real, SS> {
        let mut q = self.q_common;
        q[SS - 1] = self.q_parameter[k];
        q
    }

    /// Filter `k`'s parameter kept in its hypothesis' domain.
    fn clamp(&mut self, k: usize) {
        let f = &mut self.filters[k];
        let theta = self.hypotheses[k].clamp_parameter(wide(f.x[SS - 1]));
        f.x[SS - 1] = real(theta);
    }

    /// Predicts and updates every filter, one after the other (on a
    /// processor without vector units: no packs, the least stack).
    fn step_filters<const N: usize>(&mut self, s: &Inputs<'_, N, OS>) -> Result<()> {
        self.step_filters_from(s, 0)
    }

    /// [`Self::step_filters`] of filters `first..H` alone.
    fn step_filters_from<const N: usize>(
        &mut self,
        s: &Inputs<'_, N, OS>,
        first: usize,
    ) -> Result<()> {
        for k in first..H {
            let prop = s.model(self.hypotheses[k]).propagation(
                &self.filters[k].x,
                s.u,
                s.dt,
                self.substeps,
            );
            self.finish_one(k, &prop, s.z, s.r)?;
        }
        Ok(())
    }

    /// Filter `k`'s propagation finished, its prediction and its update,
    /// alone.
    fn finish_one(
        &mut self,
        k: usize,
        prop: &Propagation<SS>,
        z: Option<&SVector<Real, OS>>,
        r: &SVector<Real, OS>,
    ) -> Result<()> {
        let q = self.q(k);
        let f = &mut self.filters[k];
        let (xn, fm) = prop.finish(&f.x);
        f.predict_augmented(xn, &fm, &q);
        if let Some(z) = z {
            self.log_likelihood[k] = f.update_leading_likelihood(z, r)?;
        }
        self.clamp(k);
        Ok(())
    }

    /// [`Self::step_filters`] with the filters stepped [`LANES`] at a time,
    /// one per lane of a pack ([`super::lanes`], [`super::pack_model`]): the
    /// same operations in the same order for each, so the same results bit
    /// for bit. A group of filters is stepped whole in lanes and written
    /// only where every lane succeeded, so the filters before a failing
    /// group are as one at a time would leave them, and the failing group
    /// on is stepped one filter at a time: an error leaves the bank as
    /// [`Self::step_filters`] would (no copy of the bank is made for it).
    /// From a group with a stiff sample on, the stiff filters are stepped
    /// alone and the others in packs; should one of those fail, that part
    /// of the bank is put back and stepped one filter at a time.
    #[cfg(feature = "std")]
    fn step_filters_packed<const N: usize>(
        &mut self,
        s: &Inputs<'_, N, OS>,
        path: Path,
    ) -> Result<()> {
        #[cfg_attr(feature = "f32-filters", allow(unused_mut))]
        let mut first = 0;
        #[cfg_attr(feature = "f32-filters", allow(unused_mut))]
        let mut packed = [None; LANES];
        #[cfg(not(feature = "f32-filters"))]
        {
            while H - first >= 2 {
                let count = (H - first).min(LANES);
                match self.step_group(s, path, first, count, &mut packed) {
                    Group::Stepped => first += count,
                    Group::Failed => return self.step_filters_from(s, first),
                    // `packed` holds the group's propagations
                    Group::Stiff => break,
                }
            }
            // a last filter alone (no group stiff): stepped as alone
            if H - first < 2 {
                return self.step_filters_from(s, first);
            }
        }
        let (filters, log_likelihood) = (self.filters.clone(), self.log_likelihood);
        if self.try_packed(s, path, first, packed).is_none() {
            (self.filters, self.log_likelihood) = (filters, log_likelihood);
            self.step_filters_from(s, first)?;
        }
        Ok(())
    }

    /// Filters `first..H` stepped, the stiff ones alone and the others
    /// [`LANES`] at a time; `lanes`, where not `None`, the propagations of
    /// the group from `first` (as [`Self::step_group`] leaves them). `None`
    /// where a filter failed (the bank then half stepped).
    #[cfg(feature = "std")]
    fn try_packed<const N: usize>(
        &mut self,
        s: &Inputs<'_, N, OS>,
        path: Path,
        mut first: usize,
        mut lanes: [Option<Propagation<SS>>; LANES],
    ) -> Option<()> {
        let (z, r) = (s.z, s.r);
        let mut pending = [0usize; LANES];
        let mut starts = [Propagation::Done(SVector::zeros(), SMatrix::zeros()); LANES];
        let mut n = 0;
        #[cfg_attr(feature = "f32-filters", allow(unused_variables))]
        let start = first;
        while first < H {
            let count = (H - first).min(LANES);
            // the groups after the first, whole in lanes where they can be
            #[cfg(not(feature = "f32-filters"))]
            if first > start && count >= 2 {
                lanes = [None; LANES];
                match self.step_group(s, path, first, count, &mut lanes) {
                    Group::Stepped => {
                        first += count;
                        continue;
                    }
                    Group::Failed => return None,
                    Group::Stiff => {}
                }
            }
            for l in 0..count {
                let k = first + l;
                let prop = lanes[l].take().unwrap_or_else(|| {
                    s.model(self.hypotheses[k]).propagation(
                        &self.filters[k].x,
                        s.u,
                        s.dt,
                        self.substeps,
                    )
                });
                // a stiff sample's transition is its own (no shared
                // arithmetic left but the update, which a pack does not
                // repay here)
                if let Propagation::Done(..) = prop {
                    self.finish_one(k, &prop, z, r).ok()?;
                    continue;
                }
                (pending[n], starts[n]) = (k, prop);
                n += 1;
                if n == LANES {
                    self.run_pack(&pending, &starts, z, r, path)?;
                    n = 0;
                }
            }
            first += count;
        }
        match n {
            0 => {}
            1 => self.finish_one(pending[0], &starts[0], z, r).ok()?,
            n => self.run_pack(&pending[..n], &starts[..n], z, r, path)?,
        }
        Some(())
    }

    /// Filters `first .. first + count` (2 to [`LANES`]) propagated,
    /// predicted and updated in the lanes of a pack from start to end
    /// ([`super::pack_model`], then `lanes`; the same results bit for bit
    /// as one filter at a time), their parameters clamped. Where a
    /// filter's sample is stiff nothing is written and `out` holds the
    /// others' propagations.
    #[cfg(all(feature = "std", not(feature = "f32-filters")))]
    fn step_group<const N: usize>(
        &mut self,
        s: &Inputs<'_, N, OS>,
        path: Path,
        first: usize,
        count: usize,
        out: &mut [Option<Propagation<SS>>; LANES],
    ) -> Group {
        // unused lanes repeat the last filter
        let which: [usize; LANES] = fill(first, |l| first + l.min(count - 1));
        let models: [FilterModel<'_, N>; LANES] =
            core::array::from_fn(|l| s.model(self.hypotheses[which[l]]));
        let group = GroupLanes {
            model: PackModel::new(core::array::from_fn(|l| &models[l])),
            which,
            count,
            q: fill(SVector::zeros(), |l| self.q(which[l])),
            u: s.u,
            dt: s.dt,
            substeps: self.substeps,
            z: s.z,
            r: s.r,
        };
        let outcome = group_dispatch(
            path == Path::Best && avx2(),
            &group,
            &mut self.filters,
            &mut self.log_likelihood,
            out,
        );
        if let Group::Stepped = outcome {
            for k in first..first + count {
                self.clamp(k);
            }
        }
        outcome
    }

    /// The propagation's rest, prediction and update of the filters
    /// `which` (2 to [`LANES`] of them, from `starts`; unused lanes repeat
    /// the last filter), each filter then updated in place; `None` where a
    /// lane failed.
    #[cfg(feature = "std")]
    fn run_pack(
        &mut self,
        which: &[usize],
        starts: &[Propagation<SS>],
        z: Option<&SVector<Real, OS>>,
        r: &SVector<Real, OS>,
        path: Path,
    ) -> Option<()> {
        let lane = |l: usize| l.min(which.len() - 1);
        let ql: [SVector<Real, SS>; LANES] = core::array::from_fn(|l| self.q(which[lane(l)]));
        let sl: [&Propagation<SS>; LANES] = core::array::from_fn(|l| &starts[lane(l)]);
        let lanes = PackLanes {
            which,
            q: &ql,
            starts: &sl,
            z,
            r,
        };
        if !pack_run_dispatch(path, &lanes, &mut self.filters, &mut self.log_likelihood) {
            return None;
        }
        for &k in which {
            self.clamp(k);
        }
        Some(())
    }

    /// After a gap in the data: every filter restarts its states `[ω, W]`
    /// at the measurement `z` with the measurements' variances `r`
    /// (`diag R`; no prediction across the gap), keeping its fault
    /// parameter with its variance, and the hypothesis probabilities.
    pub fn restart_at(&mut self, z: &SVector<f64, OS>, r: &SVector<f64, OS>) {
        for f in &mut self.filters {
            f.x.fixed_rows_mut::<OS>(0).copy_from(&z.cast());
            let var = f.p[(SS - 1, SS - 1)];
            f.p = SMatrix::zeros();
            for i in 0..OS {
                f.p[(i, i)] = real(r[i]);
            }
            f.p[(SS - 1, SS - 1)] = var;
        }
    }

    /// Filters whose probability sits at the floor restart their common
    /// states `[ω, W]` (and that block of `P`) from the most probable filter,
    /// keeping their own parameter. A filter that has been wrong for a while
    /// would otherwise carry a stale state, and when its hypothesis becomes
    /// true (a fault ends, another starts) it would need many samples to
    /// converge before its likelihood could win. Restarted this way its
    /// likelihood at the next sample is the one-step test of its own model.
    fn restart_losers(&mut self) {
        let (best, _) = self.best();
        let x = self.filters[best].x.fixed_rows::<OS>(0).into_owned();
        let p = self.filters[best].p.fixed_view::<OS, OS>(0, 0).into_owned();
        for k in 0..H {
            if k != best && self.prob[k] <= RESTART_FACTOR * self.floor {
                let f = &mut self.filters[k];
                f.x.fixed_rows_mut::<OS>(0).copy_from(&x);
                let var = f.p[(SS - 1, SS - 1)];
                f.p = SMatrix::zeros();
                f.p.fixed_view_mut::<OS, OS>(0, 0).copy_from(&p);
                f.p[(SS - 1, SS - 1)] = var;
            }
        }
    }

    fn reweigh(&mut self) {
        let mut lp: [Real; H] = self.prob;
        each(&mut lp, Transcendental::Ln);
        let mut max = Real::NEG_INFINITY;
        for k in 0..H {
            lp[k] += self.log_likelihood[k];
            max = max.max(lp[k]);
        }
        // each exponential once: for the sum and for its own share
        let mut e: [Real; H] = core::array::from_fn(|k| lp[k] - max);
        each(&mut e, Transcendental::Exp);
        let sum: Real = e.iter().sum();
        let scale = 1.0 - H as Real * self.floor;
        for k in 0..H {
            self.prob[k] = self.floor + scale * e[k] / sum;
        }
    }

    /// Hypotheses, in filter order.
    pub fn hypotheses(&self) -> &[Hypothesis; H] {
        &self.hypotheses
    }
    /// Posterior probabilities, in filter order (sum to 1).
    pub fn probabilities(&self) -> [f64; H] {
        self.prob.map(wide)
    }
    /// Log-likelihood of each filter's last measurement.
    pub fn log_likelihoods(&self) -> [f64; H] {
        self.log_likelihood.map(wide)
    }
    /// The filters.
    pub fn filters(&self) -> &[Ekf<SS, OS>; H] {
        &self.filters
    }
    /// Index and probability of the most probable hypothesis.
    pub fn best(&self) -> (usize, f64) {
        let mut best = 0;
        for k in 1..H {
            if self.prob[k] > self.prob[best] {
                best = k;
            }
        }
        (best, wide(self.prob[best]))
    }
    /// Augmented parameter of filter `k` (internal units).
    pub fn parameter(&self, k: usize) -> f64 {
        wide(self.filters[k].x[SS - 1])
    }
    /// Standard deviation of filter `k`'s parameter.
    pub fn parameter_std(&self, k: usize) -> f64 {
        wide(real::sqrt(self.filters[k].p[(SS - 1, SS - 1)].max(0.0)))
    }
    /// Probability-weighted state `[ω, W]` (eq. 18).
    pub fn fused_state(&self) -> SVector<f64, OS> {
        let mut x = SVector::<Real, OS>::zeros();
        for k in 0..H {
            x += self.filters[k].x.fixed_rows::<OS>(0) * self.prob[k];
        }
        x.cast()
    }
}

/// One sample's inputs to every filter of a bank, in the filters' scalar.
struct Inputs<'a, const N: usize, const OS: usize> {
    sc: &'a Spacecraft<N>,
    base: &'a [WheelHealth; N],
    /// The commands held over the sample.
    u: &'a SVector<Real, N>,
    dt: Real,
    /// The measurement, if any.
    z: Option<&'a SVector<Real, OS>>,
    /// Its noise variances.
    r: &'a SVector<Real, OS>,
}

impl<'a, const N: usize, const OS: usize> Inputs<'a, N, OS> {
    /// The process model of a filter assuming `hypothesis`.
    fn model(&self, hypothesis: Hypothesis) -> FilterModel<'a, N> {
        FilterModel {
            sc: self.sc,
            base: self.base,
            hypothesis,
        }
    }
}

/// How a bank runs its filters (every path gives the same results).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Path {
    /// One filter at a time.
    #[cfg_attr(all(feature = "std", not(test)), allow(dead_code))]
    Scalar,
    /// Packs, compiled for the build's baseline target (for the tests:
    /// two-lane SSE2 makes four-lane packs slower than one filter at a
    /// time, see BENCHMARKS.md).
    #[cfg(feature = "std")]
    #[cfg_attr(not(test), allow(dead_code))]
    Portable,
    /// Packs compiled for AVX2 where the processor has it (checked at run
    /// time), else one filter at a time.
    #[cfg(feature = "std")]
    Best,
}

impl Path {
    /// Packs where the standard library can ask the processor what it
    /// has; one filter at a time on a small processor without vector
    /// units for `f64` (the Cortex-M4F), where packs would only cost stack.
    #[cfg(feature = "std")]
    const DEFAULT: Path = Path::Best;
    #[cfg(not(feature = "std"))]
    const DEFAULT: Path = Path::Scalar;
}

/// What [`pack_run`] takes of a bank: the filters `which` (2 to
/// [`LANES`]; unused lanes repeat the last), each lane's process noise and
/// propagation, and the measurement with its noise variances.
#[cfg(feature = "std")]
struct PackLanes<'a, const SS: usize, const OS: usize> {
    which: &'a [usize],
    q: &'a [SVector<Real, SS>; LANES],
    starts: &'a [&'a Propagation<SS>; LANES],
    z: Option<&'a SVector<Real, OS>>,
    r: &'a SVector<Real, OS>,
}

/// The propagation's rest, prediction and update of a pack of filters,
/// from gathering their states and covariances into lanes to writing them
/// back (with their log-likelihoods, where there is a measurement); false,
/// and nothing written, where a lane failed. One body for every path, so
/// the gathers and scatters compile for AVX2 with the arithmetic.
#[cfg(feature = "std")]
#[inline(always)]
fn pack_run<T: Lanes4, const SS: usize, const OS: usize, const H: usize>(
    s: &PackLanes<'_, SS, OS>,
    filters: &mut [Ekf<SS, OS>; H],
    log_likelihood: &mut [Real; H],
) -> bool {
    let which = s.which;
    let lane = |l: usize| l.min(which.len() - 1);
    let (sl, ql) = (s.starts, s.q);
    let fl: [&Ekf<SS, OS>; LANES] = fill(&filters[which[0]], |l| &filters[which[lane(l)]]);
    let zero = T::splat(0.0);
    // each pack built from its lanes' values at once (not lane by lane
    // in memory, which the vector loads that follow would stall on)
    let mut x: [T; SS] = fill(zero, |i| T::from_lanes(fill(0.0, |l| fl[l].x[i])));
    let mut p: Mat<T, SS> = fill([zero; SS], |j| {
        fill(zero, |i| T::from_lanes(fill(0.0, |l| fl[l].p.data.0[j][i])))
    });
    // each lane's `Ac` and `g` (zero where its propagation holds none),
    // matched once per lane, not once per element
    let zero_ac = SMatrix::<Real, SS, SS>::zeros();
    let zero_g = SVector::<Real, SS>::zeros();
    let acl: [&SMatrix<Real, SS, SS>; LANES] = fill(&zero_ac, |l| match sl[l] {
        Propagation::Linear { ac, .. } | Propagation::Explicit { ac, .. } => ac,
        Propagation::Done(..) => &zero_ac,
    });
    let gl: [&SVector<Real, SS>; LANES] = fill(&zero_g, |l| match sl[l] {
        Propagation::Linear { g, .. } => g,
        _ => &zero_g,
    });
    let inputs: PackInputs<'_, T, SS, OS> = PackInputs {
        starts: *sl,
        ac: fill([zero; SS], |j| {
            fill(zero, |i| T::from_lanes(fill(0.0, |l| acl[l].data.0[j][i])))
        }),
        g: fill(zero, |i| T::from_lanes(fill(0.0, |l| gl[l][i]))),
        q: fill(zero, |i| T::from_lanes(fill(0.0, |l| ql[l][i]))),
        z: s.z.map(|z| fill(zero, |i| T::splat(z[i]))),
        r: fill(zero, |i| T::splat(s.r[i])),
    };
    let u = pack_step(&inputs, &mut x, &mut p);
    if (u.innovation_ok & u.state_ok) != lanes::all_lanes::<T>() {
        return false;
    }
    let xl: [[Real; LANES]; SS] = fill([0.0; LANES], |i| x[i].lanes());
    let pl: Mat<[Real; LANES], SS> = fill([[0.0; LANES]; SS], |j| {
        fill([0.0; LANES], |i| p[j][i].lanes())
    });
    let ll = u.log_likelihood.lanes();
    for (l, &k) in which.iter().enumerate() {
        let f = &mut filters[k];
        for j in 0..SS {
            f.x[j] = xl[j][l];
            for i in 0..SS {
                f.p.data.0[j][i] = pl[j][i][l];
            }
        }
        if s.z.is_some() {
            log_likelihood[k] = ll[l];
        }
    }
    true
}

/// What a pack of filters shares but its states and covariances: each
/// lane's propagation, `Ac = A dt` and `g = f(x) dt` (zero where a lane's
/// propagation holds no such thing), the process noise, and the
/// measurement with its noise variances (the same in every lane).
#[cfg(feature = "std")]
struct PackInputs<'a, T, const SS: usize, const OS: usize> {
    starts: [&'a Propagation<SS>; LANES],
    ac: Mat<T, SS>,
    g: [T; SS],
    q: [T; SS],
    z: Option<[T; OS]>,
    r: [T; OS],
}

/// The rest of the propagation (the linearized step and the transition),
/// the prediction and the update of a pack of filters: each lane's state
/// and transition are formed as `Propagation::finish` forms them (the
/// linearized step and the transition computed for every lane, what a
/// lane's propagation already holds written over them).
#[cfg(feature = "std")]
#[inline(always)]
fn pack_step<T: Lanes4, const SS: usize, const OS: usize>(
    inputs: &PackInputs<'_, T, SS, OS>,
    x: &mut [T; SS],
    p: &mut Mat<T, SS>,
) -> Update<T> {
    let mut y = lanes::linear_step(x, &inputs.ac, &inputs.g);
    let mut f = lanes::transition(&inputs.ac);
    let explicit = inputs
        .starts
        .iter()
        .any(|s| !matches!(s, Propagation::Linear { .. }));
    if explicit {
        let mut yl: [[Real; LANES]; SS] = fill([0.0; LANES], |i| y[i].lanes());
        let done = inputs
            .starts
            .iter()
            .any(|s| matches!(s, Propagation::Done(..)));
        let mut fl: Mat<[Real; LANES], SS> = if done {
            fill([[0.0; LANES]; SS], |j| {
                fill([0.0; LANES], |i| f[j][i].lanes())
            })
        } else {
            [[[0.0; LANES]; SS]; SS]
        };
        for (l, start) in inputs.starts.iter().enumerate() {
            match start {
                Propagation::Linear { .. } => {}
                Propagation::Explicit { y: ys, .. } => {
                    for i in 0..SS {
                        yl[i][l] = ys[i];
                    }
                }
                Propagation::Done(ys, fs) => {
                    for j in 0..SS {
                        yl[j][l] = ys[j];
                        for i in 0..SS {
                            fl[j][i][l] = fs.data.0[j][i];
                        }
                    }
                }
            }
        }
        y = fill(y[0], |i| T::from_lanes(yl[i]));
        if done {
            f = fill(f[0], |j| fill(f[0][0], |i| T::from_lanes(fl[j][i])));
        }
    }
    *x = y;
    lanes::predict_update(x, p, &f, &inputs.q, inputs.z.as_ref(), &inputs.r)
}

/// What became of a group of filters stepped in a pack ([`Bank::step_group`]).
#[cfg(all(feature = "std", not(feature = "f32-filters")))]
enum Group {
    /// Propagated, predicted and updated.
    Stepped,
    /// A lane failed (an innovation or a state not positive and finite).
    Failed,
    /// A lane's sample is stiff: nothing written.
    Stiff,
}

/// What [`group_run`] takes of a bank: the pack's model, the filters of
/// its lanes (`count` of them; unused lanes repeat the last), their process
/// noise, and the sample's inputs.
#[cfg(all(feature = "std", not(feature = "f32-filters")))]
struct GroupLanes<'m, 'a, 's, const N: usize, const SS: usize, const OS: usize> {
    model: PackModel<'m, 'a, N>,
    which: [usize; LANES],
    count: usize,
    q: [SVector<Real, SS>; LANES],
    u: &'s SVector<Real, N>,
    dt: Real,
    substeps: u32,
    z: Option<&'s SVector<Real, OS>>,
    r: &'s SVector<Real, OS>,
}

/// A group of filters from their states to their updates in the lanes of
/// a pack: the propagation (`PackModel::lanes_propagation`), then what
/// [`pack_step`] does with the propagation's results, each lane's state
/// the linearized step's or RK4's, selected; each filter then written
/// back. Where a lane is stiff nothing is written and `out` gets the
/// lanes' propagations.
#[cfg(all(feature = "std", not(feature = "f32-filters")))]
#[inline(always)]
fn group_run<T: Vector, const N: usize, const SS: usize, const OS: usize, const H: usize>(
    g: &GroupLanes<'_, '_, '_, N, SS, OS>,
    filters: &mut [Ekf<SS, OS>; H],
    log_likelihood: &mut [Real; H],
    out: &mut [Option<Propagation<SS>>; LANES],
) -> Group {
    let fl: [&Ekf<SS, OS>; LANES] = fill(&filters[g.which[0]], |l| &filters[g.which[l]]);
    let zero = T::splat(0.0);
    let x: [T; SS] = fill(zero, |i| T::from_lanes(fill(0.0, |l| fl[l].x[i])));
    let prop = g.model.lanes_propagation(&x, g.u, g.dt, g.substeps);
    if prop.stiff.iter().any(|&v| v) {
        prop.unpack(g.dt, out);
        return Group::Stiff;
    }
    let mut p: Mat<T, SS> = fill([zero; SS], |j| {
        fill(zero, |i| T::from_lanes(fill(0.0, |l| fl[l].p.data.0[j][i])))
    });
    // the linearized step's start `g = f(x) dt` (its state is kept only
    // in the lanes that take it)
    let dt = T::splat(g.dt);
    let step: [T; SS] = fill(zero, |i| prop.k1[i] * dt);
    let linear = lanes::linear_step(&x, &prop.ac, &step);
    let f = lanes::transition(&prop.ac);
    let take = T::mask(prop.linear);
    let mut x: [T; SS] = fill(zero, |i| T::pick(take, linear[i], prop.y[i]));
    let q: [T; SS] = fill(zero, |i| T::from_lanes(fill(0.0, |l| g.q[l][i])));
    let z: Option<[T; OS]> = g.z.map(|z| fill(zero, |i| T::splat(z[i])));
    let r: [T; OS] = fill(zero, |i| T::splat(g.r[i]));
    let u = lanes::predict_update(&mut x, &mut p, &f, &q, z.as_ref(), &r);
    if (u.innovation_ok & u.state_ok) != lanes::all_lanes::<T>() {
        return Group::Failed;
    }
    let xl: [[Real; LANES]; SS] = fill([0.0; LANES], |i| x[i].lanes());
    let pl: Mat<[Real; LANES], SS> = fill([[0.0; LANES]; SS], |j| {
        fill([0.0; LANES], |i| p[j][i].lanes())
    });
    let ll = u.log_likelihood.lanes();
    for l in 0..g.count {
        let k = g.which[l];
        let f = &mut filters[k];
        for j in 0..SS {
            f.x[j] = xl[j][l];
            for i in 0..SS {
                f.p.data.0[j][i] = pl[j][i][l];
            }
        }
        if g.z.is_some() {
            log_likelihood[k] = ll[l];
        }
    }
    Group::Stepped
}

/// [`group_run`] compiled for AVX2, its lanes AVX registers.
///
/// # Safety
/// The processor must support AVX2.
#[cfg(all(feature = "std", not(feature = "f32-filters"), target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)]
unsafe fn group_avx2<const N: usize, const SS: usize, const OS: usize, const H: usize>(
    g: &GroupLanes<'_, '_, '_, N, SS, OS>,
    filters: &mut [Ekf<SS, OS>; H],
    log_likelihood: &mut [Real; H],
    out: &mut [Option<Propagation<SS>>; LANES],
) -> Group {
    group_run::<Avx, N, SS, OS, H>(g, filters, log_likelihood, out)
}

/// [`group_run`] on AVX2 where `avx2` (the caller has found the processor
/// to support it), else on the build's baseline target with [`Pack`]s.
#[cfg(all(feature = "std", not(feature = "f32-filters")))]
#[inline(never)]
fn group_dispatch<const N: usize, const SS: usize, const OS: usize, const H: usize>(
    avx2: bool,
    g: &GroupLanes<'_, '_, '_, N, SS, OS>,
    filters: &mut [Ekf<SS, OS>; H],
    log_likelihood: &mut [Real; H],
    out: &mut [Option<Propagation<SS>>; LANES],
) -> Group {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the caller has found the processor to support AVX2.
        #[allow(unsafe_code)]
        return unsafe { group_avx2(g, filters, log_likelihood, out) };
    }
    let _ = avx2;
    group_run::<Pack, N, SS, OS, H>(g, filters, log_likelihood, out)
}

/// [`pack_step`] compiled for AVX2 (four `f64` lanes per instruction).
///
/// # Safety
/// The processor must support AVX2.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)]
unsafe fn pack_run_avx2<const SS: usize, const OS: usize, const H: usize>(
    s: &PackLanes<'_, SS, OS>,
    filters: &mut [Ekf<SS, OS>; H],
    log_likelihood: &mut [Real; H],
) -> bool {
    #[cfg(not(feature = "f32-filters"))]
    return pack_run::<Avx, SS, OS, H>(s, filters, log_likelihood);
    #[cfg(feature = "f32-filters")]
    return pack_run::<Pack, SS, OS, H>(s, filters, log_likelihood);
}

/// [`each`]'s functions.
#[derive(Clone, Copy)]
enum Transcendental {
    Ln,
    Exp,
}

impl Transcendental {
    /// The scalar routine (`real`'s) at `x`.
    fn of(self, x: Real) -> Real {
        match self {
            Self::Ln => real::ln(x),
            Self::Exp => real::exp(x),
        }
    }
}

/// `real::ln` or `real::exp` of each value, in place: on a host with AVX2
/// four at a time in its lanes (`pack_math`'s, `libm`'s results bit for
/// bit), the rest one at a time.
#[inline]
fn each<const H: usize>(v: &mut [Real; H], f: Transcendental) {
    #[cfg(all(feature = "std", not(feature = "f32-filters"), target_arch = "x86_64"))]
    if H >= LANES && avx2() {
        // SAFETY: the processor supports AVX2.
        #[allow(unsafe_code)]
        unsafe {
            each_avx2(v, f)
        };
        return;
    }
    for x in v.iter_mut() {
        *x = f.of(*x);
    }
}

/// [`each`] compiled for AVX2.
///
/// # Safety
/// The processor must support AVX2.
#[cfg(all(feature = "std", not(feature = "f32-filters"), target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)]
unsafe fn each_avx2<const H: usize>(v: &mut [Real; H], f: Transcendental) {
    use super::pack_math::avx2;
    let mut chunks = v.chunks_exact_mut(LANES);
    for c in &mut chunks {
        let x = avx2::load(Pack([c[0], c[1], c[2], c[3]]));
        let y = match f {
            Transcendental::Ln => avx2::log(x),
            Transcendental::Exp => avx2::exp(x),
        };
        c.copy_from_slice(&avx2::store(y).0);
    }
    for x in chunks.into_remainder() {
        *x = f.of(*x);
    }
}

/// Whether the processor runs AVX2 (checked once, then cached by the
/// standard library).
#[cfg(feature = "std")]
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}

/// [`pack_run`] on `path`'s instructions: AVX2 for [`Path::Best`] (which
/// runs packs only where the processor has it), the build's baseline
/// otherwise.
#[cfg(feature = "std")]
fn pack_run_dispatch<const SS: usize, const OS: usize, const H: usize>(
    path: Path,
    s: &PackLanes<'_, SS, OS>,
    filters: &mut [Ekf<SS, OS>; H],
    log_likelihood: &mut [Real; H],
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if path == Path::Best && avx2() {
        // SAFETY: the processor has been found to support AVX2.
        #[allow(unsafe_code)]
        return unsafe { pack_run_avx2(s, filters, log_likelihood) };
    }
    let _ = path;
    pack_run::<Pack, SS, OS, H>(s, filters, log_likelihood)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{Cause, FaultKind, PlantState};
    use crate::sim::{ClosedLoop, Fault, Maneuver, Sample, SimConfig, Simulator};

    fn r3() -> SVector<f64, 6> {
        SVector::from([1e-10, 1e-10, 1e-10, 2.5e-3, 2.5e-3, 2.5e-3])
    }

    /// A sample's measurement vector `[gyro, tachometers]`.
    fn measurement(s: &Sample<3>) -> SVector<f64, 6> {
        SVector::from_iterator(
            s.measurement
                .gyro
                .iter()
                .chain(s.measurement.wheel_speed.iter())
                .copied(),
        )
    }

    /// EMMAE's hypotheses for the triad.
    fn emmae_hypotheses() -> [Hypothesis; 4] {
        core::array::from_fn(|k| match k {
            0 => Hypothesis::NoFault,
            k => Hypothesis::DeliveredTorque { wheel: k - 1 },
        })
    }

    /// No fault and the four causes of `wheel`.
    fn cause_hypotheses(wheel: usize) -> [Hypothesis; 5] {
        core::array::from_fn(|k| match k {
            0 => Hypothesis::NoFault,
            k => Hypothesis::Cause {
                wheel,
                cause: Cause::ALL[k - 1],
            },
        })
    }

    /// `count` samples of the reference triad flying the sinusoidal
    /// maneuver, the wheels starting at `wheel0` rad/s.
    fn flown(faults: Vec<Fault>, wheel0: [f64; 3], count: usize) -> Vec<Sample<3>> {
        let mut sim =
            Simulator::new(Spacecraft::reference(), SimConfig::default(), faults).unwrap();
        sim.set_state(PlantState::new(
            crate::math::quat_identity(),
            nalgebra::Vector3::zeros(),
            SVector::from(wheel0),
        ));
        let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
        (0..count).map(|_| lp.step(None)).collect()
    }

    fn run_bank(kind: Option<FaultKind>, steps: usize) -> Bank<7, 6, 5> {
        let sc = Spacecraft::reference();
        let faults = kind
            .map(|k| {
                vec![Fault {
                    wheel: 0,
                    kind: k,
                    onset: 0.0,
                    end: None,
                }]
            })
            .unwrap_or_default();
        let sim = Simulator::new(sc.clone(), SimConfig::default(), faults).unwrap();
        let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
        let hyps = cause_hypotheses(0);
        let cfg = BankConfig::default();
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let s0 = lp.step(None);
        let z = measurement;
        let mut bank = Bank::new(&sc, &cfg, hyps, &z(&s0), &r3(), 0.1);
        let mut u = s0.cmd;
        for _ in 0..steps {
            let s = lp.step(None);
            bank.step(&sc, &base, &u, 0.1, Some(&z(&s)), &r3()).unwrap();
            let sum: f64 = bank.probabilities().iter().sum();
            // to the rounding of the filters' scalar (f64, or f32)
            let tol = 1e-12_f64.max(16.0 * real::EPSILON);
            assert!((sum - 1.0).abs() < tol, "probabilities sum to {sum}");
            assert!(bank
                .probabilities()
                .iter()
                .all(|p| *p >= cfg.probability_floor * (1.0 - tol)));
            u = s.cmd;
        }
        bank
    }

    #[test]
    fn true_hypothesis_wins_on_synthetic_data() {
        let b = run_bank(Some(FaultKind::Gain(0.3)), 100);
        assert_eq!(b.best().0, 1, "K should win: {:?}", b.probabilities());
        assert!(
            (b.parameter(1) - 0.3).abs() < 0.05,
            "gain estimate {}",
            b.parameter(1)
        );
        let b = run_bank(None, 100);
        // nominal: no hypothesis should explain the data better than no-fault
        // by much; the no-fault filter has no extra parameter uncertainty.
        assert!(b.probabilities()[0] > 0.2, "{:?}", b.probabilities());
    }

    #[test]
    fn a_bank_restarted_in_place_equals_a_new_one() {
        // a bank that ran for a while (probabilities, states, covariances
        // far from their start), restarted in place on other hypotheses
        let mut used = run_bank(Some(FaultKind::Viscous(4e-4)), 50);
        let sc = Spacecraft::reference();
        let cfg = BankConfig {
            probability_floor: 1e-3,
            ..BankConfig::default()
        };
        let hyps = core::array::from_fn(|k| {
            if k == 0 {
                Hypothesis::NoFault
            } else {
                Hypothesis::Cause {
                    wheel: 2,
                    cause: Cause::ALL[k - 1],
                }
            }
        });
        let z0 = SVector::from([1e-3, -2e-3, 3e-4, 10.0, -20.0, 30.0]);
        used.start(&sc, &cfg, hyps, &z0, &r3(), 0.1);
        assert_eq!(used, Bank::new(&sc, &cfg, hyps, &z0, &r3(), 0.1));
    }

    /// Every number of a bank, as bits.
    fn bits<const SS: usize, const OS: usize, const H: usize>(b: &Bank<SS, OS, H>) -> Vec<u64> {
        let mut v: Vec<u64> = b
            .prob
            .iter()
            .chain(&b.log_likelihood)
            .map(|x| wide(*x).to_bits())
            .collect();
        for f in &b.filters {
            v.extend(f.x.iter().chain(f.p.iter()).map(|x| wide(*x).to_bits()));
        }
        v
    }

    /// A bank run on each path over the same data, compared bit for bit
    /// after every step; returns how many filter steps took packs.
    fn paths_agree<const H: usize>(
        hyps: [Hypothesis; H],
        faults: Vec<Fault>,
        wheel0: [f64; 3],
        steps: usize,
    ) -> usize {
        let sc = Spacecraft::reference();
        let data = flown(faults, wheel0, steps + 1);
        let cfg = BankConfig::default();
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let start = Bank::<7, 6, H>::new(&sc, &cfg, hyps, &measurement(&data[0]), &r3(), 0.1);
        let mut banks = [start.clone(), start.clone(), start];
        let paths = [Path::Scalar, Path::Portable, Path::Best];
        let mut linear = 0;
        for (k, w) in data.windows(2).enumerate() {
            // every 17th sample without a measurement (a prediction only)
            let zk = (k % 17 != 16).then(|| measurement(&w[1]));
            for (bank, path) in banks.iter_mut().zip(paths) {
                bank.step_on(path, &sc, &base, &w[0].cmd, 0.1, zk.as_ref(), &r3())
                    .unwrap();
            }
            assert_eq!(
                bits(&banks[0]),
                bits(&banks[1]),
                "step {k}: packs (baseline) differ"
            );
            assert_eq!(
                bits(&banks[0]),
                bits(&banks[2]),
                "step {k}: packs (best) differ"
            );
            linear += (0..H)
                .filter(|&j| {
                    let model = FilterModel {
                        sc: &sc,
                        base: &base,
                        hypothesis: hyps[j],
                    };
                    let x = banks[0].filters[j].x;
                    matches!(
                        model.propagation(&x, &w[1].cmd.cast(), 0.1, cfg.substeps),
                        Propagation::Linear { .. }
                    )
                })
                .count();
        }
        linear
    }

    #[test]
    fn a_filter_failing_after_packed_groups_leaves_the_bank_as_one_at_a_time() {
        // thirteen filters (groups of four, four, four and one): one filter
        // whose covariance is not finite fails, after groups that stepped
        // whole in lanes; and the same with the first group stiff (a
        // resting wheel under a large Coulomb level), where the rest is
        // stepped in the fallback's packs
        let sc = Spacecraft::reference();
        let full: [Hypothesis; 13] = core::array::from_fn(|k| match k {
            0 => Hypothesis::NoFault,
            k => Hypothesis::Cause {
                wheel: (k - 1) / 4,
                cause: Cause::ALL[(k - 1) % 4],
            },
        });
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let u = SVector::from([1e-3, -2e-3, 5e-4]);
        for (speeds, stiff) in [
            ([150.0, -150.0, 150.0], false),
            ([0.0, -150.0, 150.0], true),
        ] {
            let z0 = SVector::from([1e-3, -2e-3, 3e-4, speeds[0], speeds[1], speeds[2]]);
            let start = Bank::<7, 6, 13>::new(&sc, &BankConfig::default(), full, &z0, &r3(), 0.1);
            for failing in [1, 5, 9, 12] {
                let mut bad = start.clone();
                if stiff {
                    // RW1's Coulomb filter (index 3) at a large level
                    bad.filters[3].x[6] = 0.5;
                }
                bad.filters[failing].p[(6, 6)] = Real::NAN;
                let mut banks = [bad.clone(), bad.clone(), bad.clone()];
                let errors: Vec<_> = banks
                    .iter_mut()
                    .zip([Path::Scalar, Path::Portable, Path::Best])
                    .map(|(b, path)| b.step_on(path, &sc, &base, &u, 0.1, Some(&z0), &r3()))
                    .collect();
                assert!(errors[0].is_err(), "filter {failing} should fail");
                assert_eq!(errors[0], errors[1]);
                assert_eq!(errors[0], errors[2]);
                assert_eq!(
                    bits(&banks[0]),
                    bits(&banks[1]),
                    "{failing}: baseline packs"
                );
                assert_eq!(bits(&banks[0]), bits(&banks[2]), "{failing}: best packs");
            }
        }
    }

    #[test]
    fn a_failing_filter_leaves_a_packed_bank_as_one_at_a_time() {
        // a measurement the filters cannot take (NaN: the state comes out
        // non-finite; a negative noise variance: the innovation variance is
        // not positive): the same error, and the same bank after it, on
        // every path
        let sc = Spacecraft::reference();
        let hyps = emmae_hypotheses();
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let z0 = SVector::from([1e-3, -2e-3, 3e-4, 150.0, -150.0, 150.0]);
        let start = Bank::<7, 6, 4>::new(&sc, &BankConfig::default(), hyps, &z0, &r3(), 0.1);
        let u = SVector::from([1e-3, -2e-3, 5e-4]);
        let mut nan = z0;
        nan[4] = f64::NAN;
        let mut negative = r3();
        negative[3] = -1.0;
        for (z, r, what) in [
            (nan, r3(), "state covariance"),
            (z0, negative, "innovation covariance"),
        ] {
            let mut banks = [start.clone(), start.clone(), start.clone()];
            let errors: Vec<_> = banks
                .iter_mut()
                .zip([Path::Scalar, Path::Portable, Path::Best])
                .map(|(b, path)| {
                    b.step_on(path, &sc, &base, &u, 0.1, Some(&z), &r)
                        .unwrap_err()
                })
                .collect();
            for e in &errors {
                assert_eq!(*e, crate::error::Error::NotPositiveDefinite { what });
            }
            // NaN compares unequal to itself, so compare the bits
            assert_eq!(bits(&banks[0]), bits(&banks[1]), "{what}: baseline packs");
            assert_eq!(bits(&banks[0]), bits(&banks[2]), "{what}: best packs");
            assert_ne!(
                bits(&banks[0]),
                bits(&start),
                "{what}: the failed step changed the bank"
            );
        }
    }

    #[test]
    fn reweighing_logs_and_exponentials_equal_one_at_a_time_bit_for_bit() {
        // `each`, four at a time where the host has AVX2, against the
        // scalar routines: probabilities down to the floor and below, and
        // exponents down to where `exp` underflows
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        for _ in 0..20_000 {
            let p: [Real; 13] =
                core::array::from_fn(|_| real(10f64.powf(-rng.random_range(0.0..320.0))));
            let e: [Real; 13] = core::array::from_fn(|_| real(-rng.random_range(0.0..760.0)));
            let (mut lp, mut ee) = (p, e);
            each(&mut lp, Transcendental::Ln);
            each(&mut ee, Transcendental::Exp);
            for k in 0..13 {
                assert_eq!(lp[k].to_bits(), real::ln(p[k]).to_bits(), "ln({:e})", p[k]);
                assert_eq!(
                    ee[k].to_bits(),
                    real::exp(e[k]).to_bits(),
                    "exp({:e})",
                    e[k]
                );
            }
        }
    }

    #[test]
    fn packed_filters_equal_one_at_a_time_bit_for_bit() {
        let emmae = emmae_hypotheses();
        let full: [Hypothesis; 13] = core::array::from_fn(|k| match k {
            0 => Hypothesis::NoFault,
            k => Hypothesis::Cause {
                wheel: (k - 1) / 4,
                cause: Cause::ALL[(k - 1) % 4],
            },
        });
        let spinning = [150.0, -150.0, 150.0];
        // spinning wheels: (nearly) every filter takes the linearized step
        let linear = paths_agree(emmae, vec![], spinning, 300);
        assert!(linear > 4 * 300 * 9 / 10, "{linear} linear filter steps");
        // a wheel that a fault stops, one from rest: packs, packs of fewer
        // than four and filters alone, mixed
        let stop = Fault {
            wheel: 1,
            kind: FaultKind::Dead,
            onset: 5.0,
            end: None,
        };
        let linear = paths_agree(full, vec![stop], [40.0, -60.0, 0.0], 300);
        assert!(
            linear > 0 && linear < 13 * 300,
            "{linear} linear filter steps"
        );
        let linear = paths_agree(emmae, vec![], [0.0; 3], 200);
        assert!(linear < 4 * 200, "{linear} linear filter steps");
    }

    /// Best per-step time of `H` filters over `data` on each path, the
    /// paths interleaved four times.
    fn time_paths<const H: usize>(label: &str, hyps: [Hypothesis; H], data: &[Sample<3>]) {
        let sc = Spacecraft::reference();
        let (z, r) = (measurement, r3());
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let cfg = BankConfig::default();
        for path in [Path::Scalar, Path::Portable, Path::Best].repeat(4) {
            let mut best = f64::INFINITY;
            for _ in 0..60 {
                let mut b = Bank::<7, 6, H>::new(&sc, &cfg, hyps, &z(&data[0]), &r, 0.1);
                let t = std::time::Instant::now();
                for w in data.windows(2) {
                    b.step_on(path, &sc, &base, &w[0].cmd, 0.1, Some(&z(&w[1])), &r)
                        .unwrap();
                }
                best = best.min(t.elapsed().as_secs_f64() / (data.len() - 1) as f64 * 1e6);
            }
            println!("{label}, {path:?}: {best:.3} us per bank step");
        }
    }

    /// A timing probe, not a test: the three paths of a bank step side by
    /// side in one process (`cargo test --release --lib bank_paths_timing
    /// -- --ignored --nocapture`; see BENCHMARKS.md). EMMAE's 4-filter bank
    /// and a 5-filter cause bank on the triad, wheels spinning at ±150 rad/s
    /// (the linearized step) and from rest (RK4 and the stiff path), 600
    /// samples each, best of 60 runs per path, the paths interleaved four
    /// times.
    #[test]
    #[ignore = "a timing probe: run with --ignored --nocapture"]
    fn bank_paths_timing() {
        let emmae = emmae_hypotheses();
        let causes = cause_hypotheses(0);
        let spinning = flown(vec![], [150.0, -150.0, 150.0], 600);
        time_paths("EMMAE, spinning", emmae, &spinning);
        time_paths("EMMAE, from rest", emmae, &flown(vec![], [0.0; 3], 600));
        time_paths("causes of RW1, spinning", causes, &spinning);
        let dead = Fault {
            wheel: 0,
            kind: FaultKind::Dead,
            onset: 0.0,
            end: None,
        };
        time_paths(
            "causes of RW1, dead from rest",
            causes,
            &flown(vec![dead], [0.0; 3], 600),
        );
    }
}
