//! Attack step arithmetic on flattened `[N, D]` rows: projection onto the
//! threat set `N(s) ∩ bounds = {z : ‖z − s‖_p ≤ ε} ∩ [low, high]`, the signed
//! gradient step of FGSM/PGD/MAD (optionally with the SGLD noise of SA-PPO's
//! maximal-action-difference attack), and the final rounding of a perturbed
//! point into the observation dtype toward its clean observation.
//!
//! Gradients come from the caller (torch); this module only moves points.
//! Row `i` draws its noise from stream `i` of the stepper's seed, so a
//! vector-env member has a stream of its own.

use crate::ball::{check_bounds, Ball, Norm};
use crate::error::{CoreError, CoreResult};
use crate::neighbourhood::ObsScalar;
use crate::rng::{self, Stream};
use ndarray::{Array2, ArrayView2, Zip};

/// Checks that every radius-like entry (`eps`, step sizes) fits `dim` features.
fn check_radii(arg: &'static str, values: &[f64], dim: usize) -> CoreResult<()> {
    if values.len() != 1 && values.len() != dim {
        return Err(CoreError::shape(arg, format!("a scalar or {dim} per-feature values"), format!("{} values", values.len())));
    }
    if let Some((j, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite() || **v < 0.0) {
        return Err(CoreError::invalid(arg, format!("entry {j} is {v}: every entry must be a finite number >= 0")));
    }
    Ok(())
}

/// Value `j` of a scalar-or-per-feature list.
#[inline]
fn at(values: &[f64], j: usize) -> f64 {
    if values.len() == 1 {
        values[0]
    } else {
        values[j]
    }
}

/// Checks that `arr` is `[n, d]` (when `n` is given) and holds no NaN.
fn check_rows(arg: &'static str, arr: &ArrayView2<f64>, n: Option<usize>, d: usize) -> CoreResult<()> {
    if arr.ncols() != d || n.is_some_and(|n| arr.nrows() != n) {
        let rows = n.map_or("N".to_string(), |n| n.to_string());
        return Err(CoreError::shape(arg, format!("[{rows}, {d}] (flattened observations)"), format!("{:?}", arr.shape())));
    }
    if let Some(((i, j), v)) = arr.indexed_iter().find(|(_, v)| v.is_nan()) {
        return Err(CoreError::invalid(arg, format!("row {i}, feature {j} is {v}: pass finite values")));
    }
    Ok(())
}

/// Writes the steepest-ascent direction of `grad` under `norm` into `out`:
/// `sign(g)` for L∞, `g / ‖g‖₂` for L2, and zero for a zero gradient (no move).
pub fn ascent_direction(norm: Norm, grad: &[f64], out: &mut [f64]) {
    match norm {
        Norm::Linf => {
            for (o, g) in out.iter_mut().zip(grad) {
                *o = if *g > 0.0 {
                    1.0
                } else if *g < 0.0 {
                    -1.0
                } else {
                    0.0
                };
            }
        }
        Norm::L2 => {
            // Scale by the largest entry first so the squared sum cannot overflow.
            let peak = grad.iter().fold(0.0_f64, |m, g| m.max(g.abs()));
            let norm = if peak > 0.0 { peak * grad.iter().map(|g| (g / peak).powi(2)).sum::<f64>().sqrt() } else { 0.0 };
            for (o, g) in out.iter_mut().zip(grad) {
                *o = if norm > 0.0 { g / norm } else { 0.0 };
            }
        }
    }
}

/// The threat set of one attack: a ball (radii scaled by `unit`: 255 for
/// uint8 images measured in [0, 1] units) intersected with `[low, high]`, and
/// the random streams of the SGLD noise.
#[derive(Debug, Clone)]
pub struct AttackStepper {
    ball: Ball,
    low: Vec<f64>,
    high: Vec<f64>,
    unit: f64,
    seed: u64,
    streams: Vec<Stream>,
}

impl AttackStepper {
    /// A stepper for observations of `low.len()` features; `low`/`high` are the
    /// bounds of the space the attack works in (±inf where unbounded).
    pub fn new(ball: Ball, low: Vec<f64>, high: Vec<f64>, unit: f64, seed: u64) -> CoreResult<Self> {
        check_bounds(&low, &high)?;
        ball.check_dim(low.len())?;
        if !unit.is_finite() || unit <= 0.0 {
            return Err(CoreError::invalid("unit", format!("it is {unit}: pass a finite scale > 0 (1 for floats, 255 for uint8)")));
        }
        if let Some(j) = (0..low.len()).find(|&j| !ball.eps_at(j, unit).is_finite()) {
            return Err(CoreError::invalid("unit", format!("eps · unit overflows at feature {j} (unit {unit}): pass a smaller unit or eps")));
        }
        Ok(AttackStepper { ball, low, high, unit, seed, streams: Vec::new() })
    }

    /// Number of features per observation.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// The ball.
    pub fn ball(&self) -> &Ball {
        &self.ball
    }

    /// The scale of the radii.
    pub fn unit(&self) -> f64 {
        self.unit
    }

    /// The seed of the noise streams.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Restarts every noise stream from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.seed = seed;
        self.streams.clear();
    }

    /// Checks that the clean observations are `[N, D]`, free of NaN and inside the bounds.
    fn check_centre(&self, centre: &ArrayView2<f64>) -> CoreResult<()> {
        check_rows("centre", centre, None, self.dim())?;
        for (i, row) in centre.outer_iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                if v.is_infinite() {
                    // An infinite observation has no threat set, even where the space is unbounded.
                    return Err(CoreError::invalid("centre", format!("row {i}, feature {j} is {v}: pass finite observations")));
                }
                if v < self.low[j] || v > self.high[j] {
                    return Err(CoreError::OutOfBounds { arg: "centre", row: i, feature: j, value: v, low: self.low[j], high: self.high[j] });
                }
            }
        }
        Ok(())
    }

    /// `point` moved into the ball around `centre` and the bounds, row by row.
    pub fn project(&self, centre: ArrayView2<f64>, point: ArrayView2<f64>) -> CoreResult<Array2<f64>> {
        self.check_centre(&centre)?;
        check_rows("point", &point, Some(centre.nrows()), self.dim())?;
        let mut out = point.to_owned();
        self.project_into(centre, &mut out);
        Ok(out)
    }

    fn project_into(&self, centre: ArrayView2<f64>, out: &mut Array2<f64>) {
        // Contiguous rows are projected in place; others go through scratch rows reused
        // across the loop (allocated at most once each).
        let (mut c_buf, mut p_buf) = (Vec::new(), Vec::new());
        Zip::from(out.rows_mut()).and(centre.rows()).for_each(|mut p, c| {
            let c = match c.to_slice() {
                Some(c) => c,
                None => {
                    c_buf.clear();
                    c_buf.extend(c.iter().copied());
                    &c_buf
                }
            };
            match p.as_slice_mut() {
                Some(row) => self.ball.project(c, row, &self.low, &self.high, self.unit),
                None => {
                    p_buf.clear();
                    p_buf.extend(p.iter().copied());
                    self.ball.project(c, &mut p_buf, &self.low, &self.high, self.unit);
                    p.assign(&ndarray::ArrayView1::from(&p_buf));
                }
            }
        });
    }

    /// One signed gradient-ascent step, then projection:
    /// `Π(z + α ⊙ dir(g + σ·ξ))` with `dir` the [`ascent_direction`] of the
    /// norm, `α` the step size (scalar or per feature, raw units: already
    /// scaled by the caller), `ξ` standard normal noise from the row's stream
    /// and `σ = noise` (0 for PGD, the SGLD factor for MAD). Pass `−g` to descend.
    pub fn step(
        &mut self,
        centre: ArrayView2<f64>,
        point: ArrayView2<f64>,
        grad: ArrayView2<f64>,
        step_size: &[f64],
        noise: f64,
    ) -> CoreResult<Array2<f64>> {
        let d = self.dim();
        self.check_centre(&centre)?;
        let n = centre.nrows();
        check_rows("point", &point, Some(n), d)?;
        check_rows("grad", &grad, Some(n), d)?;
        if let Some(((i, j), v)) = grad.indexed_iter().find(|(_, v)| v.is_infinite()) {
            return Err(CoreError::invalid("grad", format!("row {i}, feature {j} is {v}: the victim's loss gradient must be finite")));
        }
        check_radii("step_size", step_size, d)?;
        if !noise.is_finite() || noise < 0.0 {
            return Err(CoreError::invalid("noise", format!("it is {noise}: pass a finite noise scale >= 0")));
        }
        rng::extend_streams(&mut self.streams, self.seed, n);
        let mut out = point.to_owned();
        let mut g = vec![0.0; d];
        let mut xi = vec![0.0; d];
        let mut dir = vec![0.0; d];
        for (i, mut row) in out.rows_mut().into_iter().enumerate() {
            g.iter_mut().zip(grad.row(i)).for_each(|(a, b)| *a = *b);
            if noise > 0.0 {
                rng::fill_standard_normal(&mut self.streams[i], &mut xi);
                g.iter_mut().zip(&xi).for_each(|(a, x)| *a += noise * x);
            }
            ascent_direction(self.ball.norm(), &g, &mut dir);
            for (j, z) in row.iter_mut().enumerate() {
                *z += at(step_size, j) * dir[j];
            }
        }
        self.project_into(centre, &mut out);
        Ok(out)
    }
}

/// A perturbed point `point` (f64, the observation's raw units) stored in the
/// observation dtype `T`: clipped to `[low, high]`, then rounded toward its
/// clean observation `centre` (see [`ObsScalar::toward`]), so rounding never
/// takes it farther from the centre in any feature and it stays in every ball
/// around the centre that held it.
pub fn round_toward<T: ObsScalar>(centre: ArrayView2<T>, point: ArrayView2<f64>, low: &[f64], high: &[f64]) -> CoreResult<Array2<T>> {
    check_bounds(low, high)?;
    let d = low.len();
    if centre.ncols() != d {
        return Err(CoreError::shape("centre", format!("[N, {d}] (flattened observations)"), format!("{:?}", centre.shape())));
    }
    check_rows("point", &point, Some(centre.nrows()), d)?;
    for ((i, j), c) in centre.indexed_iter() {
        let v = c.to_f64();
        if v.is_nan() || v < low[j] || v > high[j] {
            return Err(CoreError::OutOfBounds { arg: "centre", row: i, feature: j, value: v, low: low[j], high: high[j] });
        }
    }
    Ok(Zip::indexed(&centre).and(&point).map_collect(|(_, j), c, p| T::toward(p.clamp(low[j], high[j]), c.to_f64())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{array, Array2};

    fn stepper(norm: Norm, eps: Vec<f64>, d: usize, lo: f64, hi: f64, unit: f64) -> AttackStepper {
        let ball = Ball::new(norm, eps).unwrap_or_else(|e| unreachable!("{e}"));
        AttackStepper::new(ball, vec![lo; d], vec![hi; d], unit, 11).unwrap_or_else(|e| unreachable!("{e}"))
    }

    fn inside(s: &AttackStepper, centre: &Array2<f64>, out: &Array2<f64>) {
        for (c, p) in centre.rows().into_iter().zip(out.rows()) {
            let (c, p) = (c.to_vec(), p.to_vec());
            assert!(s.ball().contains(&c, &p, s.unit(), 1e-12), "outside ball: {c:?} {p:?}");
            assert!(p.iter().zip(&s.low).zip(&s.high).all(|((v, l), h)| v >= l && v <= h), "outside bounds: {p:?}");
        }
    }

    #[test]
    fn linf_step_moves_by_sign_and_l2_step_by_unit_direction() {
        let mut s = stepper(Norm::Linf, vec![1.0], 3, -10.0, 10.0, 1.0);
        let c = Array2::<f64>::zeros((1, 3));
        let g = array![[2.0, -0.5, 0.0]];
        let out = s.step(c.view(), c.view(), g.view(), &[0.25], 0.0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(out, array![[0.25, -0.25, 0.0]]);
        let mut s = stepper(Norm::L2, vec![1.0], 2, -10.0, 10.0, 1.0);
        let c = Array2::<f64>::zeros((2, 2));
        let g = array![[3.0, 4.0], [0.0, 0.0]];
        let out = s.step(c.view(), c.view(), g.view(), &[0.5], 0.0).unwrap_or_else(|e| unreachable!("{e}"));
        assert!((out[[0, 0]] - 0.3).abs() < 1e-12 && (out[[0, 1]] - 0.4).abs() < 1e-12);
        // Zero gradient: no move.
        assert_eq!(out.row(1).to_vec(), vec![0.0, 0.0]);
    }

    #[test]
    fn huge_gradients_keep_a_unit_l2_direction() {
        let mut dir = [0.0; 2];
        ascent_direction(Norm::L2, &[1e300, 1e300], &mut dir);
        assert!((dir[0] - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12, "{dir:?}");
    }

    #[test]
    fn steps_are_projected_onto_ball_and_bounds() {
        let mut s = stepper(Norm::Linf, vec![0.1], 2, 0.0, 1.0, 1.0);
        let c = array![[0.05, 0.5]];
        let g = array![[-1.0, 1.0]];
        let out = s.step(c.view(), c.view(), g.view(), &[1.0], 0.0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(out, array![[0.0, 0.6]]);
    }

    /// Property: whatever the gradient, noise, step size, radii (scalar or per
    /// feature) and unit, every step lands inside the ball and the bounds.
    #[test]
    fn every_step_lands_inside_ball_and_bounds() {
        let mut r = rng::stream(5, 5);
        for trial in 0..60 {
            let d = 1 + trial % 6;
            let n = 1 + trial % 4;
            let unit = if trial % 3 == 0 { 255.0 } else { 1.0 };
            let (lo, hi) = if unit > 1.0 { (0.0, 255.0) } else { (-1.0, 1.0) };
            for norm in [Norm::Linf, Norm::L2] {
                let per_feature: Vec<f64> = (0..d).map(|_| 0.2 * rng::unit(&mut r)).collect();
                for eps in [vec![0.01 + 0.2 * rng::unit(&mut r)], per_feature] {
                    let mut s = stepper(norm, eps, d, lo, hi, unit);
                    let c = Array2::from_shape_fn((n, d), |_| lo + (hi - lo) * rng::unit(&mut r));
                    let mut z = c.clone();
                    for t in 0..5 {
                        let g = Array2::from_shape_fn((n, d), |_| rng::symmetric_unit(&mut r) * 10f64.powi(t - 2));
                        let alpha = vec![unit * 0.5 * rng::unit(&mut r)];
                        z = s.step(c.view(), z.view(), g.view(), &alpha, t as f64 * 0.1).unwrap_or_else(|e| unreachable!("{e}"));
                        inside(&s, &c, &z);
                    }
                    let wild = Array2::from_shape_fn((n, d), |_| 1e3 * rng::symmetric_unit(&mut r));
                    let p = s.project(c.view(), wild.view()).unwrap_or_else(|e| unreachable!("{e}"));
                    inside(&s, &c, &p);
                }
            }
        }
    }

    #[test]
    fn same_seed_same_noise_and_rows_have_own_streams() {
        let c = Array2::<f64>::zeros((2, 4));
        let g = Array2::<f64>::zeros((2, 4));
        let mut a = stepper(Norm::Linf, vec![1.0], 4, -5.0, 5.0, 1.0);
        let mut b = a.clone();
        let x = a.step(c.view(), c.view(), g.view(), &[0.1], 1.0).unwrap_or_else(|e| unreachable!("{e}"));
        let y = b.step(c.view(), c.view(), g.view(), &[0.1], 1.0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(x, y);
        assert_ne!(x.row(0), x.row(1));
        // Pure noise on a zero gradient: every feature moves by ±α.
        assert!(x.iter().all(|v| (v.abs() - 0.1).abs() < 1e-12));
        let z = a.step(c.view(), c.view(), g.view(), &[0.1], 1.0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_ne!(x, z, "streams advance between calls");
        a.reseed(11);
        let w = a.step(c.view(), c.view(), g.view(), &[0.1], 1.0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(w, x);
    }

    #[test]
    fn rounding_toward_the_centre_stays_in_the_ball() {
        let c = array![[10u8, 200, 0]];
        let p = array![[12.9, 196.2, -3.0]];
        let out = round_toward(c.view(), p.view(), &[0.0; 3], &[255.0; 3]).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(out, array![[12u8, 197, 0]]);
        let c32 = array![[0.1f32, -0.3]];
        let p = array![[0.1 + 0.05, -0.3 - 0.05]];
        let out = round_toward(c32.view(), p.view(), &[-1.0; 2], &[1.0; 2]).unwrap_or_else(|e| unreachable!("{e}"));
        for j in 0..2 {
            assert!((out[[0, j]] as f64 - c32[[0, j]] as f64).abs() <= (p[[0, j]] - c32[[0, j]] as f64).abs());
        }
    }

    #[test]
    fn rejects_bad_input() {
        let ball = Ball::new(Norm::Linf, vec![0.1, 0.2]).unwrap_or_else(|e| unreachable!("{e}"));
        assert!(matches!(AttackStepper::new(ball, vec![0.0; 3], vec![1.0; 3], 1.0, 0), Err(CoreError::Shape { arg: "eps", .. })));
        let ball = Ball::new(Norm::Linf, vec![0.1]).unwrap_or_else(|e| unreachable!("{e}"));
        assert!(matches!(AttackStepper::new(ball.clone(), vec![0.0], vec![1.0], 0.0, 0), Err(CoreError::InvalidValue { arg: "unit", .. })));
        assert!(matches!(AttackStepper::new(ball, vec![1.0], vec![0.0], 1.0, 0), Err(CoreError::InvalidValue { arg: "low", .. })));
        let mut s = stepper(Norm::Linf, vec![0.1], 2, 0.0, 1.0, 1.0);
        let c = array![[0.5, 0.5]];
        let nan = array![[f64::NAN, 0.0]];
        assert!(matches!(s.step(c.view(), c.view(), nan.view(), &[0.1], 0.0), Err(CoreError::InvalidValue { arg: "grad", .. })));
        let inf = array![[f64::INFINITY, 0.0]];
        assert!(matches!(s.step(c.view(), c.view(), inf.view(), &[0.1], 0.0), Err(CoreError::InvalidValue { arg: "grad", .. })));
        let g = array![[1.0, 0.0]];
        assert!(matches!(s.step(c.view(), c.view(), g.view(), &[-0.1], 0.0), Err(CoreError::InvalidValue { arg: "step_size", .. })));
        assert!(matches!(s.step(c.view(), c.view(), g.view(), &[0.1, 0.1, 0.1], 0.0), Err(CoreError::Shape { arg: "step_size", .. })));
        assert!(matches!(s.step(c.view(), c.view(), g.view(), &[0.1], f64::NAN), Err(CoreError::InvalidValue { arg: "noise", .. })));
        let wide = Array2::<f64>::zeros((1, 3));
        assert!(matches!(s.project(c.view(), wide.view()), Err(CoreError::Shape { arg: "point", .. })));
        let out = array![[2.0, 0.5]];
        assert!(matches!(s.project(out.view(), c.view()), Err(CoreError::OutOfBounds { arg: "centre", feature: 0, .. })));
        let c8 = array![[3u8]];
        assert!(matches!(
            round_toward(c8.view(), array![[1.0]].view(), &[5.0], &[9.0]),
            Err(CoreError::OutOfBounds { arg: "centre", .. })
        ));
    }
}
