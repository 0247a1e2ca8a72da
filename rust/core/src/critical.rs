//! Bookkeeping of the critical-point attack (Sun et al. 2020).
//!
//! Every `M` steps the adversary tries N-step forced action sequences from a
//! snapshot of the real env, scores each with a damage metric, and attacks
//! with the most damaging one if its damage exceeds `Δ`. The simulation lives
//! in Python (it steps the real env); this module owns the sequences and the
//! choice:
//! - [`discrete_sequences`]: all `A^N` sequences in lexicographic order when
//!   there are at most `max_sequences` of them, else `max_sequences` distinct
//!   ones drawn uniformly from stream `draw` of `seed`;
//! - [`box_sequences`]: `count` sequences of continuous actions drawn uniformly
//!   in the action box from stream `draw` of `seed`;
//! - [`critical_choice`]: the first sequence of largest damage, if that damage
//!   exceeds `Δ`.

use crate::error::{CoreError, CoreResult};
use crate::rng;
use ndarray::{Array2, Array3};
use rand::RngExt;
use std::collections::HashSet;

fn at_least_one(arg: &'static str, v: usize, what: &str) -> CoreResult<()> {
    if v == 0 {
        return Err(CoreError::invalid(arg, format!("it is 0: {what}")));
    }
    Ok(())
}

/// The number of N-step sequences over `n_actions` actions, if it fits in a `u64`.
pub fn sequence_count(n_actions: usize, horizon: usize) -> Option<u64> {
    let h = u32::try_from(horizon).ok()?;
    (n_actions as u64).checked_pow(h)
}

/// `[S, horizon]` forced action sequences over `0..n_actions`.
pub fn discrete_sequences(n_actions: usize, horizon: usize, max_sequences: usize, seed: u64, draw: u64) -> CoreResult<Array2<i64>> {
    at_least_one("n_actions", n_actions, "the action space has no actions")?;
    at_least_one("n", horizon, "force at least one step (n >= 1)")?;
    at_least_one("max_sequences", max_sequences, "try at least one sequence")?;
    let rows: Vec<Vec<i64>> = match sequence_count(n_actions, horizon) {
        Some(total) if total <= max_sequences as u64 => (0..total).map(|i| digits(i, n_actions, horizon)).collect(),
        _ => sample_distinct(n_actions, horizon, max_sequences, seed, draw),
    };
    let flat: Vec<i64> = rows.into_iter().flatten().collect();
    let s = flat.len() / horizon;
    Array2::from_shape_vec((s, horizon), flat).map_err(|e| CoreError::invalid("n", e.to_string()))
}

/// Sequence number `i` in lexicographic order, the first step most significant.
fn digits(mut i: u64, base: usize, horizon: usize) -> Vec<i64> {
    let mut out = vec![0i64; horizon];
    for slot in out.iter_mut().rev() {
        *slot = (i % base as u64) as i64;
        i /= base as u64;
    }
    out
}

/// `count` distinct sequences drawn uniformly (there are more than `count`).
fn sample_distinct(base: usize, horizon: usize, count: usize, seed: u64, draw: u64) -> Vec<Vec<i64>> {
    let mut stream = rng::stream(seed, draw);
    let mut seen = HashSet::with_capacity(count);
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let seq: Vec<i64> = (0..horizon).map(|_| stream.random_range(0..base) as i64).collect();
        if seen.insert(seq.clone()) {
            out.push(seq);
        }
    }
    out
}

/// `[count, horizon, D]` sequences of actions uniform in `[low, high]`.
pub fn box_sequences(low: &[f64], high: &[f64], horizon: usize, count: usize, seed: u64, draw: u64) -> CoreResult<Array3<f64>> {
    at_least_one("n", horizon, "force at least one step (n >= 1)")?;
    at_least_one("max_sequences", count, "try at least one sequence")?;
    if low.len() != high.len() || low.is_empty() {
        return Err(CoreError::shape("high", format!("{} bounds, as many as `low` (>= 1)", low.len()), format!("{}", high.len())));
    }
    if let Some(j) = (0..low.len()).find(|&j| !(low[j].is_finite() && high[j].is_finite() && low[j] <= high[j])) {
        return Err(CoreError::invalid(
            "low",
            format!("action bounds of dimension {j} are [{}, {}]: sampling needs finite bounds with low <= high", low[j], high[j]),
        ));
    }
    let d = low.len();
    let mut stream = rng::stream(seed, draw);
    let flat: Vec<f64> = (0..count * horizon * d)
        .map(|i| {
            let j = i % d;
            low[j] + (high[j] - low[j]) * rng::unit(&mut stream)
        })
        .collect();
    Array3::from_shape_vec((count, horizon, d), flat).map_err(|e| CoreError::invalid("n", e.to_string()))
}

/// The index of the first largest damage if it exceeds `delta`, else `None`.
pub fn critical_choice(damages: &[f64], delta: f64) -> CoreResult<Option<usize>> {
    if delta.is_nan() {
        return Err(CoreError::invalid("delta", "it is NaN: pass the damage threshold Δ as a number"));
    }
    if let Some(i) = damages.iter().position(|d| d.is_nan()) {
        return Err(CoreError::invalid("damages", format!("damage {i} is NaN: the damage metric must return numbers")));
    }
    let mut best: Option<(usize, f64)> = None;
    for (i, &d) in damages.iter().enumerate() {
        if best.is_none_or(|(_, b)| d > b) {
            best = Some((i, d));
        }
    }
    Ok(best.filter(|&(_, d)| d > delta).map(|(i, _)| i))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_action_sets_are_enumerated_in_order() {
        let s = discrete_sequences(2, 2, 16, 0, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(s, ndarray::array![[0, 0], [0, 1], [1, 0], [1, 1]]);
        let s = discrete_sequences(3, 3, 27, 0, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(s.nrows(), 27);
        let set: HashSet<Vec<i64>> = s.outer_iter().map(|r| r.to_vec()).collect();
        assert_eq!(set.len(), 27);
    }

    #[test]
    fn large_action_sets_are_sampled_distinct_and_seeded() {
        let a = discrete_sequences(5, 4, 40, 9, 2).unwrap_or_else(|e| unreachable!("{e}"));
        let b = discrete_sequences(5, 4, 40, 9, 2).unwrap_or_else(|e| unreachable!("{e}"));
        let c = discrete_sequences(5, 4, 40, 9, 3).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.dim(), (40, 4));
        let set: HashSet<Vec<i64>> = a.outer_iter().map(|r| r.to_vec()).collect();
        assert_eq!(set.len(), 40);
        assert!(a.iter().all(|&x| (0..5).contains(&x)));
        // A count beyond u64 still samples.
        let huge = discrete_sequences(18, 40, 8, 1, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(huge.dim(), (8, 40));
    }

    #[test]
    fn box_sequences_lie_in_the_box() {
        let s = box_sequences(&[-1.0, 0.0], &[1.0, 0.5], 3, 50, 4, 0).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(s.dim(), (50, 3, 2));
        for row in s.outer_iter() {
            for a in row.outer_iter() {
                assert!((-1.0..=1.0).contains(&a[0]) && (0.0..=0.5).contains(&a[1]));
            }
        }
        assert_eq!(s, box_sequences(&[-1.0, 0.0], &[1.0, 0.5], 3, 50, 4, 0).unwrap_or_else(|e| unreachable!("{e}")));
        assert!(box_sequences(&[-1.0], &[f64::INFINITY], 1, 1, 0, 0).is_err());
        assert!(box_sequences(&[-1.0], &[1.0, 2.0], 1, 1, 0, 0).is_err());
    }

    #[test]
    fn choice_takes_the_first_largest_above_delta() {
        assert_eq!(critical_choice(&[0.0, 3.0, 1.0, 3.0], 1.0).ok(), Some(Some(1)));
        assert_eq!(critical_choice(&[0.0, 1.0], 1.0).ok(), Some(None));
        assert_eq!(critical_choice(&[], 0.0).ok(), Some(None));
        assert_eq!(critical_choice(&[-5.0, -2.0], f64::NEG_INFINITY).ok(), Some(Some(1)));
        assert!(critical_choice(&[f64::NAN], 0.0).is_err());
        assert!(critical_choice(&[1.0], f64::NAN).is_err());
    }

    #[test]
    fn rejects_empty_arguments() {
        assert!(matches!(discrete_sequences(0, 2, 4, 0, 0), Err(CoreError::InvalidValue { arg: "n_actions", .. })));
        assert!(matches!(discrete_sequences(2, 0, 4, 0, 0), Err(CoreError::InvalidValue { arg: "n", .. })));
        assert!(matches!(discrete_sequences(2, 2, 0, 0, 0), Err(CoreError::InvalidValue { arg: "max_sequences", .. })));
    }
}
