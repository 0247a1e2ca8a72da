//! Scalar helpers that reproduce numpy / Python float semantics bit for bit.
//!
//! `np.dot` of two 2-vectors is `a0 * b0 + a1 * b1` (OpenBLAS's Haswell ddot, which the exact tier
//! pins with `OPENBLAS_CORETYPE=Haswell`: its SkylakeX kernel, picked by default on AVX-512 CPUs,
//! fuses the second product), `np.linalg.norm` of a 2-vector is `sqrt(x * x + y * y)` (the same
//! ddot); Python's float `%` is `fmod` plus the divisor when the
//! signs differ; `max`/`min` keep the first argument on ties; `np.clip` is `min(max(x, lo), hi)`.

use std::f64::consts::PI;

/// A 2-vector `[x, y]`.
pub type V2 = [f64; 2];

/// `np.dot(a, b)` of 2-vectors.
#[inline]
pub fn dot(a: V2, b: V2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// `fma(a, b, c)`, skipping the libm call where the result is known exactly: `b = ±1`
/// (`a * b` is exact, so the fused result is the rounded sum) and `b = 0` with `a` finite and
/// `c != 0` (the exact product is a signed zero, which leaves a non-zero `c` unchanged).
#[inline]
pub fn fma(a: f64, b: f64, c: f64) -> f64 {
    if b == 1.0 {
        a + c
    } else if b == -1.0 {
        -a + c
    } else if b == 0.0 && a.is_finite() && c != 0.0 {
        c
    } else {
        a.mul_add(b, c)
    }
}

/// `np.linalg.norm(a)` of a 2-vector.
#[inline]
pub fn norm(a: V2) -> f64 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

#[inline]
pub fn sub(a: V2, b: V2) -> V2 {
    [a[0] - b[0], a[1] - b[1]]
}

/// Python's `a % b` for floats.
#[inline]
pub fn pymod(a: f64, b: f64) -> f64 {
    let m = a % b;
    if m != 0.0 {
        if (b < 0.0) != (m < 0.0) {
            m + b
        } else {
            m
        }
    } else {
        0.0f64.copysign(b)
    }
}

/// `utils.wrap_to_pi`: `((x + pi) % (2 pi)) - pi`.
#[inline]
pub fn wrap_to_pi(x: f64) -> f64 {
    let a = x + PI;
    // fmod(a, b) is a itself for 0 < a < b: skip the libm call on the common path
    if a > 0.0 && a < 2.0 * PI {
        a - PI
    } else {
        pymod(a, 2.0 * PI) - PI
    }
}

/// `utils.not_zero(x, eps=1e-2)`.
#[inline]
pub fn not_zero(x: f64) -> f64 {
    const EPS: f64 = 1e-2;
    if x.abs() > EPS {
        x
    } else if x >= 0.0 {
        EPS
    } else {
        -EPS
    }
}

/// `np.clip(x, lo, hi)` for a float scalar.
#[inline]
pub fn clip(x: f64, lo: f64, hi: f64) -> f64 {
    let m = if x.is_nan() || x > lo { x } else { lo };
    if m.is_nan() || m < hi {
        m
    } else {
        hi
    }
}

/// Python's builtin `max(a, b)`.
#[inline]
pub fn pymax(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

/// Python's builtin `min(a, b)`.
#[inline]
pub fn pymin(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// `utils.lmap(v, [x0, x1], [y0, y1])` = `y0 + (v - x0) * (y1 - y0) / (x1 - x0)`.
#[inline]
pub fn lmap(v: f64, x: [f64; 2], y: [f64; 2]) -> f64 {
    y[0] + (v - x[0]) * (y[1] - y[0]) / (x[1] - x[0])
}

/// `np.sign`.
#[inline]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x
    }
}

/// `np.round` (half to even) of a float.
#[inline]
pub fn round_half_even(x: f64) -> f64 {
    x.round_ties_even()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_mod_semantics() {
        assert_eq!(pymod(-1.0, 3.0), 2.0);
        assert_eq!(pymod(1.0, -3.0), -2.0);
        assert_eq!(pymod(4.5, 1.0), 0.5);
        assert!(pymod(-0.0, 1.0).is_sign_positive());
        assert!(pymod(3.0, -1.0).is_sign_negative());
    }

    #[test]
    fn wrap_is_in_range() {
        for i in -100..100 {
            let x = i as f64 * 0.37;
            let w = wrap_to_pi(x);
            assert!((-PI..PI).contains(&w), "{x} -> {w}");
        }
    }

    #[test]
    fn fma_fast_paths_equal_the_fused_result() {
        let xs = [0.0, -0.0, 1.0, -1.0, 3.5, -2.25, 1e-300, -7.0e10, 0.1, f64::INFINITY, f64::NAN];
        for &a in &xs {
            for &b in &[0.0, -0.0, 1.0, -1.0, 0.3] {
                for &c in &xs {
                    let (x, y) = (fma(a, b, c), a.mul_add(b, c));
                    assert!(x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()), "{a} {b} {c}: {x} {y}");
                }
            }
        }
    }

    #[test]
    fn clip_and_minmax_tie_rules() {
        assert_eq!(clip(5.0, 0.0, 1.0), 1.0);
        assert_eq!(clip(-5.0, 0.0, 1.0), 0.0);
        assert!(clip(f64::NAN, 0.0, 1.0).is_nan());
        assert!(pymax(-0.0, 0.0).is_sign_negative());
        assert!(pymin(0.0, -0.0).is_sign_positive());
        assert_eq!(not_zero(0.0), 0.01);
        assert_eq!(not_zero(-0.001), -0.01);
        assert_eq!(not_zero(3.0), 3.0);
        assert_eq!(lmap(25.0, [20.0, 30.0], [0.0, 1.0]), 0.5);
    }
}
