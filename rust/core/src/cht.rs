//! RAD-CHT's level weights (section 4.4 of the paper, Cognitive Hierarchy Theory).
//!
//! A level-`k` player best-responds to a mixture of the levels below it, `0..k−1`, weighted by
//! the Poisson distribution with `λ = k − 1`, truncated to those levels and renormalised:
//!
//! `w_i = (λ^i / i!) / Σ_{j<k} λ^j / j!`, `i = 0..k−1`.
//!
//! (The `e^{−λ}` factor cancels in the renormalisation.) That gives `k = 1: [1]`,
//! `k = 2: [½, ½]`, `k = 3: [.2, .4, .4]`, `k = 4: [1, 3, 4.5, 4.5] / 13`.
//!
//! The terms are built in log space by the recurrence `ln t_i = ln t_{i−1} + ln λ − ln i`
//! and normalised against the largest (log-sum-exp), so nothing overflows (`λ^i` and `i!`
//! alone would pass `f64::MAX` from `k ≈ 171`) and levels far below the mode underflow to an
//! exact 0 instead of poisoning the sum. The accumulated rounding is `O(k·ε)` relative per
//! weight; [`MAX_LEVELS`] bounds `k` well inside that.

use crate::error::{CoreError, CoreResult};

/// The largest `k` [`poisson_level_weights`] accepts. Beyond it the recurrence's accumulated
/// relative error (`≈ k·2⁻⁵³`) would still be small, but a hierarchy of more than a thousand
/// trained levels is not a CHT run but a mistake in the argument, so it is refused.
pub const MAX_LEVELS: i64 = 1000;

/// The weights over levels `0..k−1` of a level-`k` player: Poisson(`λ = k − 1`), truncated to
/// `0..k−1` and renormalised to sum to 1.
///
/// `k` is signed so a binding can pass on whatever it was given; `k < 1` and `k > MAX_LEVELS`
/// are [`CoreError::InvalidValue`] errors on `k`.
pub fn poisson_level_weights(k: i64) -> CoreResult<Vec<f64>> {
    if k < 1 {
        return Err(CoreError::invalid(
            "k",
            format!("it is {k}: a level-k player needs k >= 1 (level 1 best-responds to level 0 alone)"),
        ));
    }
    if k > MAX_LEVELS {
        return Err(CoreError::invalid(
            "k",
            format!("it is {k}: pass k <= {MAX_LEVELS} (the largest hierarchy whose weights are computed)"),
        ));
    }
    let n = k as usize;
    if n == 1 {
        return Ok(vec![1.0]);
    }
    let ln_lambda = ((k - 1) as f64).ln();
    let mut logs = Vec::with_capacity(n);
    let mut acc = 0.0_f64; // ln t_0 = ln(λ^0 / 0!) = 0
    logs.push(acc);
    for i in 1..n {
        acc += ln_lambda - (i as f64).ln();
        logs.push(acc);
    }
    let top = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut weights: Vec<f64> = logs.iter().map(|&l| (l - top).exp()).collect();
    let total: f64 = weights.iter().sum();
    for w in &mut weights {
        *w /= total;
    }
    Ok(weights)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(k: i64) -> Vec<f64> {
        poisson_level_weights(k).unwrap_or_else(|e| unreachable!("{e}"))
    }

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn the_listed_values() {
        assert_eq!(weights(1), vec![1.0]);
        assert!(close(&weights(2), &[0.5, 0.5], 1e-15));
        assert!(close(&weights(3), &[0.2, 0.4, 0.4], 1e-15));
        assert!(close(&weights(4), &[1.0 / 13.0, 3.0 / 13.0, 4.5 / 13.0, 4.5 / 13.0], 1e-15));
    }

    #[test]
    fn matches_the_closed_form_and_sums_to_one() {
        for k in 1..=60i64 {
            let lambda = (k - 1) as f64;
            let mut terms = vec![1.0_f64];
            for i in 1..k as usize {
                let prev = terms[i - 1];
                terms.push(prev * lambda / i as f64);
            }
            let total: f64 = terms.iter().sum();
            let expected: Vec<f64> = terms.iter().map(|t| t / total).collect();
            let got = weights(k);
            assert!(close(&got, &expected, 1e-12), "k = {k}: {got:?} vs {expected:?}");
            assert!((got.iter().sum::<f64>() - 1.0).abs() < 1e-12, "k = {k}");
            // The last two levels tie (λ = k − 1 makes t_{k−1} = t_{k−2}) and hold the mode.
            if k >= 2 {
                let n = k as usize;
                assert!((got[n - 1] - got[n - 2]).abs() < 1e-12, "k = {k}");
                assert!(got.iter().all(|&w| w <= got[n - 1] + 1e-15), "k = {k}");
            }
        }
    }

    #[test]
    fn large_k_stays_finite() {
        let w = weights(MAX_LEVELS);
        assert_eq!(w.len(), MAX_LEVELS as usize);
        assert!(w.iter().all(|x| x.is_finite() && *x >= 0.0));
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        assert!(w[0] == 0.0 || w[0] < 1e-300, "level 0 is far below the mode");
    }

    #[test]
    fn rejects_bad_k() {
        for k in [0, -3, MAX_LEVELS + 1, i64::MAX] {
            assert!(matches!(poisson_level_weights(k), Err(CoreError::InvalidValue { arg: "k", .. })), "k = {k}");
        }
    }
}
