//! Lp balls `{s : ‖s − z‖_p ≤ ε}` with a scalar or per-feature radius, the
//! draws inside them and the projection back onto them (intersected with the
//! observation bounds).
//!
//! A per-feature radius turns the L∞ ball into a box and the L2 ball into an
//! axis-aligned ellipsoid `Σ_j ((s_j − z_j)/ε_j)² ≤ 1`.

use crate::error::{CoreError, CoreResult};
use crate::rng::{self, Stream};
use std::str::FromStr;

/// Which norm measures the perturbation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Norm {
    /// `‖d‖_∞ = max_j |d_j|`, the paper's norm.
    Linf,
    /// `‖d‖_2`.
    L2,
}

impl FromStr for Norm {
    type Err = CoreError;
    fn from_str(s: &str) -> CoreResult<Self> {
        match s.to_ascii_lowercase().as_str() {
            "linf" | "inf" | "l_inf" => Ok(Norm::Linf),
            "l2" | "2" => Ok(Norm::L2),
            _ => Err(CoreError::UnknownChoice {
                arg: "norm",
                got: s.to_string(),
                choices: "'linf', 'l2'",
            }),
        }
    }
}

/// How offsets are drawn inside the ball.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Uniform in the ball (the paper's sampling).
    Uniform,
    /// Random corners of the L∞ box (its extreme points); for L2, uniform on the sphere.
    Sign,
}

impl FromStr for Mode {
    type Err = CoreError;
    fn from_str(s: &str) -> CoreResult<Self> {
        match s.to_ascii_lowercase().as_str() {
            "uniform" => Ok(Mode::Uniform),
            "sign" | "corners" => Ok(Mode::Sign),
            _ => Err(CoreError::UnknownChoice {
                arg: "mode",
                got: s.to_string(),
                choices: "'uniform', 'sign'",
            }),
        }
    }
}

/// Checks observation bounds: as many `high` as `low`, at least one feature, `low <= high`, no NaN.
pub fn check_bounds(low: &[f64], high: &[f64]) -> CoreResult<()> {
    if low.len() != high.len() {
        return Err(CoreError::shape("high", format!("{} bounds, as many as `low`", low.len()), format!("{}", high.len())));
    }
    if low.is_empty() {
        return Err(CoreError::invalid("low", "the observation has no features"));
    }
    if let Some(j) = (0..low.len()).find(|&j| low[j].is_nan() || high[j].is_nan() || low[j] > high[j]) {
        return Err(CoreError::invalid(
            "low",
            format!("bounds of feature {j} are [{}, {}]: need low <= high and no NaN", low[j], high[j]),
        ));
    }
    Ok(())
}

/// `c + o` rounded toward `c` where rounding to nearest would leave `|result − c| > |o|`:
/// a point at offset `o` stays no farther than `o` even when the ball's edge is not
/// representable (a radius below the spacing of floats around a large centre). Infinite sums
/// are left to the caller's clamps.
#[inline]
pub fn add_inward(c: f64, o: f64) -> f64 {
    let v = c + o;
    if v.is_finite() && (v - c).abs() > o.abs() {
        if v > c {
            v.next_down()
        } else {
            v.next_up()
        }
    } else {
        v
    }
}

/// The largest radius a ball takes: `f64::MAX / 256`, so a radius scaled to uint8 pixel levels
/// (× 255) stays finite.
pub const MAX_RADIUS: f64 = f64::MAX / 256.0;

/// A ball of radius `eps` (one value, or one per feature) in norm `norm`.
#[derive(Debug, Clone, PartialEq)]
pub struct Ball {
    norm: Norm,
    eps: Vec<f64>,
}

impl Ball {
    /// A ball; `eps` holds one radius or one per feature, each finite and ≥ 0.
    pub fn new(norm: Norm, eps: Vec<f64>) -> CoreResult<Self> {
        if eps.is_empty() {
            return Err(CoreError::invalid(
                "eps",
                "it is empty: pass one radius or one per observation feature",
            ));
        }
        if let Some((j, e)) = eps.iter().enumerate().find(|(_, e)| !e.is_finite() || **e < 0.0 || **e > MAX_RADIUS) {
            return Err(CoreError::invalid(
                "eps",
                format!("entry {j} is {e}: every radius must be a finite number in [0, {MAX_RADIUS:.1e}]"),
            ));
        }
        Ok(Ball { norm, eps })
    }

    /// The norm.
    pub fn norm(&self) -> Norm {
        self.norm
    }

    /// The radii as given (length 1 or the feature count).
    pub fn eps(&self) -> &[f64] {
        &self.eps
    }

    /// Checks that the radii fit observations of `dim` features.
    pub fn check_dim(&self, dim: usize) -> CoreResult<()> {
        if self.eps.len() == 1 || self.eps.len() == dim {
            Ok(())
        } else {
            Err(CoreError::shape(
                "eps",
                format!("a scalar or {dim} per-feature radii"),
                format!("{} radii", self.eps.len()),
            ))
        }
    }

    /// Radius of feature `j`, multiplied by `unit` (255 for uint8 images).
    #[inline]
    pub fn eps_at(&self, j: usize, unit: f64) -> f64 {
        let e = if self.eps.len() == 1 { self.eps[0] } else { self.eps[j] };
        e * unit
    }

    /// Writes one offset inside the ball into `out` (one entry per feature),
    /// radii scaled by `unit`. With `integer`, L∞ uniform offsets are uniform
    /// integers in `[-⌊ε⌋, ⌊ε⌋]` and corners sit at `±⌊ε⌋`; L2 offsets are
    /// continuous and later rounded toward the centre by the caller.
    pub fn draw_offset(&self, rng: &mut Stream, mode: Mode, unit: f64, integer: bool, out: &mut [f64]) {
        match (self.norm, mode) {
            (Norm::Linf, Mode::Uniform) => {
                for (j, o) in out.iter_mut().enumerate() {
                    let e = self.eps_at(j, unit);
                    *o = if integer {
                        rng::symmetric_int(rng, e.floor() as i64)
                    } else {
                        e * rng::symmetric_unit(rng)
                    };
                }
            }
            (Norm::Linf, Mode::Sign) => {
                for (j, o) in out.iter_mut().enumerate() {
                    let e = self.eps_at(j, unit);
                    let e = if integer { e.floor() } else { e };
                    *o = e * rng::sign(rng);
                }
            }
            (Norm::L2, mode) => {
                rng::fill_standard_normal(rng, out);
                let norm = out.iter().map(|x| x * x).sum::<f64>().sqrt();
                let dim = out.len() as f64;
                let radius = match mode {
                    Mode::Uniform => rng::unit(rng).powf(1.0 / dim),
                    Mode::Sign => 1.0,
                };
                // A direction of zero length has probability zero; keep the centre then.
                let scale = if norm > 0.0 { radius / norm } else { 0.0 };
                for (j, o) in out.iter_mut().enumerate() {
                    *o *= scale * self.eps_at(j, unit);
                }
            }
        }
    }

    /// Whether `point` lies in the ball around `centre` (radii scaled by `unit`),
    /// allowing a relative slack `tol` for floating-point rounding.
    pub fn contains(&self, centre: &[f64], point: &[f64], unit: f64, tol: f64) -> bool {
        match self.norm {
            Norm::Linf => centre.iter().zip(point).enumerate().all(|(j, (c, p))| {
                let e = self.eps_at(j, unit);
                (p - c).abs() <= e * (1.0 + tol) + tol
            }),
            Norm::L2 => {
                let q: f64 = centre
                    .iter()
                    .zip(point)
                    .enumerate()
                    .map(|(j, (c, p))| {
                        let e = self.eps_at(j, unit);
                        let d = p - c;
                        if e > 0.0 {
                            (d / e) * (d / e)
                        } else if d == 0.0 {
                            0.0
                        } else {
                            f64::INFINITY
                        }
                    })
                    .sum();
                q <= 1.0 + tol
            }
        }
    }

    /// Moves `point` into the ball around `centre`, then into `[low, high]`.
    ///
    /// L∞: coordinate-wise clipping (the exact Euclidean projection). L2 with a
    /// scalar radius: radial scaling (exact). L2 with per-feature radii: radial
    /// scaling in the ellipsoid's normalised coordinates, a point inside the
    /// ellipsoid but not always the nearest one. Clipping to the bounds never
    /// leaves the ball when the centre lies within the bounds.
    pub fn project(&self, centre: &[f64], point: &mut [f64], low: &[f64], high: &[f64], unit: f64) {
        match self.norm {
            Norm::Linf => {
                for (j, (p, c)) in point.iter_mut().zip(centre).enumerate() {
                    let e = self.eps_at(j, unit);
                    let (lo, hi) = (add_inward(*c, -e).max(f64::MIN), add_inward(*c, e).min(f64::MAX));
                    *p = p.clamp(lo, hi);
                }
            }
            Norm::L2 => {
                // The offset in the ellipsoid's normalised coordinates, t_j = (p_j − c_j) / ε_j,
                // measured against its largest entry so the squared sum cannot overflow; an
                // infinite entry (a point at infinity) keeps only the infinite directions.
                let t = |j: usize, p: f64, c: f64| {
                    let e = self.eps_at(j, unit);
                    if e > 0.0 {
                        (p - c) / e
                    } else {
                        0.0
                    }
                };
                let peak = point.iter().zip(centre).enumerate().fold(0.0_f64, |m, (j, (p, c))| m.max(t(j, *p, *c).abs()));
                if peak.is_infinite() {
                    let count = point.iter().zip(centre).enumerate().filter(|(j, (p, c))| t(*j, **p, **c).is_infinite()).count() as f64;
                    for (j, (p, c)) in point.iter_mut().zip(centre).enumerate() {
                        let tj = t(j, *p, *c);
                        *p = if tj.is_infinite() { add_inward(*c, self.eps_at(j, unit) * (tj.signum() / count.sqrt())).clamp(f64::MIN, f64::MAX) } else { *c };
                    }
                } else {
                    let norm = if peak > 0.0 {
                        peak * point.iter().zip(centre).enumerate().map(|(j, (p, c))| (t(j, *p, *c) / peak).powi(2)).sum::<f64>().sqrt()
                    } else {
                        0.0
                    };
                    for (j, (p, c)) in point.iter_mut().zip(centre).enumerate() {
                        let e = self.eps_at(j, unit);
                        if e <= 0.0 {
                            *p = *c;
                        } else if norm > 1.0 {
                            // c + ε·t/‖t‖: the offset rebuilt from t, so no (p − c) overflows back.
                            *p = add_inward(*c, e * (t(j, *p, *c) / norm)).clamp(f64::MIN, f64::MAX);
                        }
                    }
                }
            }
        }
        for ((p, lo), hi) in point.iter_mut().zip(low).zip(high) {
            *p = p.clamp(*lo, *hi);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_radii() {
        assert!(Ball::new(Norm::Linf, vec![]).is_err());
        assert!(Ball::new(Norm::Linf, vec![-0.1]).is_err());
        assert!(Ball::new(Norm::L2, vec![f64::NAN]).is_err());
        assert!(Ball::new(Norm::L2, vec![0.0, 1.0]).is_ok());
        let b = Ball::new(Norm::L2, vec![0.1, 0.2]).unwrap_or_else(|e| unreachable!("{e}"));
        assert!(b.check_dim(2).is_ok());
        assert!(matches!(b.check_dim(3), Err(CoreError::Shape { arg: "eps", .. })));
    }

    /// A radius below the float spacing around a large centre: the projection stays in the ball.
    #[test]
    fn projection_rounds_toward_the_centre() {
        let c = -1_630_571_864_326.991_5;
        let e = 1.6e-4;
        let v = add_inward(c, e);
        assert!(v - c <= e && v >= c, "{v} {c}");
        let v = add_inward(c, -e);
        assert!(c - v <= e && v <= c);
        for norm in [Norm::Linf, Norm::L2] {
            let b = Ball::new(norm, vec![e]).unwrap_or_else(|e| unreachable!("{e}"));
            let mut p = [c + 1.0, 1e300];
            b.project(&[c, 0.0], &mut p, &[f64::NEG_INFINITY; 2], &[f64::INFINITY; 2], 1.0);
            assert!(b.contains(&[c, 0.0], &p, 1.0, 1e-12), "{norm:?}: {p:?}");
        }
    }

    #[test]
    fn parses_norms() {
        assert_eq!("Linf".parse::<Norm>(), Ok(Norm::Linf));
        assert_eq!("l2".parse::<Norm>(), Ok(Norm::L2));
        assert!(matches!("l1".parse::<Norm>(), Err(CoreError::UnknownChoice { arg: "norm", .. })));
    }

    #[test]
    fn projection_lands_inside_ball_and_bounds() {
        let mut s = rng::stream(3, 0);
        for norm in [Norm::Linf, Norm::L2] {
            for eps in [vec![0.3], vec![0.1, 0.5, 0.0]] {
                let b = Ball::new(norm, eps).unwrap_or_else(|e| unreachable!("{e}"));
                for _ in 0..1000 {
                    let c = [0.2, -0.4, 0.9];
                    let mut p: Vec<f64> = (0..3).map(|_| 3.0 * rng::symmetric_unit(&mut s)).collect();
                    b.project(&c, &mut p, &[-1.0; 3], &[1.0; 3], 1.0);
                    assert!(b.contains(&c, &p, 1.0, 1e-12), "{p:?}");
                    assert!(p.iter().all(|x| (-1.0..=1.0).contains(x)));
                }
            }
        }
    }
}
