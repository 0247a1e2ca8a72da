//! The per-step CCER regret reduction of section 4.1:
//! `regret = R(z, a) − min_{s ∈ N(z)} R(s, a)`.

use crate::error::{CoreError, CoreResult};
use ndarray::{Array1, ArrayView1, ArrayView2};

/// From the reward at the observed state `[N]` and the neighbours' rewards
/// `[N, K]`, the per-step regret `[N]` and the neighbours' minimum `[N]`.
pub fn ccer_regret(reward: ArrayView1<f64>, neighbour_rewards: ArrayView2<f64>) -> CoreResult<(Array1<f64>, Array1<f64>)> {
    if neighbour_rewards.nrows() != reward.len() || neighbour_rewards.ncols() == 0 {
        return Err(CoreError::shape(
            "neighbour_rewards",
            format!("[{}, K] with K >= 1", reward.len()),
            format!("{:?}", neighbour_rewards.shape()),
        ));
    }
    if let Some(i) = neighbour_rewards.iter().position(|r| r.is_nan()) {
        return Err(CoreError::invalid(
            "neighbour_rewards",
            format!("entry {i} is NaN: the reward oracle must return finite rewards"),
        ));
    }
    let min = neighbour_rewards.map_axis(ndarray::Axis(1), |row| row.iter().copied().fold(f64::INFINITY, f64::min));
    let regret = &reward - &min;
    Ok((regret, min))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn regret_is_reward_minus_neighbour_minimum() {
        let (regret, min) = ccer_regret(array![1.0, 0.5].view(), array![[0.9, 0.2, 1.1], [0.5, 0.6, 0.7]].view())
            .unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(min, array![0.2, 0.5]);
        assert!((regret[0] - 0.8).abs() < 1e-12 && regret[1].abs() < 1e-12);
        assert!(ccer_regret(array![1.0].view(), array![[f64::NAN]].view()).is_err());
        assert!(ccer_regret(array![1.0, 2.0].view(), array![[1.0]].view()).is_err());
    }
}
