//! The per-step CCER regret reduction of section 4.1:
//! `regret = R(z, a) − min_{s ∈ N(z)} R(s, a)`.

use crate::error::{checked_size, CoreError, CoreResult};
use crate::neighbourhood::{NeighbourhoodSampler, ObsScalar};
use crate::oracles::RewardModel;
use ndarray::{Array1, Array2, ArrayView1, ArrayView2};

/// From the reward at the observed state `[N]` and the neighbours' rewards `[N, K]`, the
/// per-step regret `[N]` and the minimum `[N]` over the neighbours and `z` itself.
///
/// `z ∈ N(z)`, so `R(z, a)` joins the minimum: `regret = R(z, a) − min(R(z, a), min_k R(s_k, a))`,
/// never negative. This is the one place the rule is written; every route (the fused step, the
/// Python oracles) reduces through here.
pub fn ccer_regret(reward: ArrayView1<f64>, neighbour_rewards: ArrayView2<f64>) -> CoreResult<(Array1<f64>, Array1<f64>)> {
    if neighbour_rewards.nrows() != reward.len() || neighbour_rewards.ncols() == 0 {
        return Err(CoreError::shape(
            "neighbour_rewards",
            format!("[{}, K] with K >= 1", reward.len()),
            format!("{:?}", neighbour_rewards.shape()),
        ));
    }
    if let Some(i) = reward.iter().position(|r| r.is_nan()) {
        return Err(CoreError::invalid("reward", format!("entry {i} is NaN: pass the finite reward R(z, a) of each observation")));
    }
    if let Some(((i, k), _)) = neighbour_rewards.indexed_iter().find(|(_, r)| r.is_nan()) {
        return Err(CoreError::invalid(
            "neighbour_rewards",
            format!("row {i}, neighbour {k} is NaN: the reward oracle must return finite rewards"),
        ));
    }
    let min = ndarray::Zip::from(&reward)
        .and(neighbour_rewards.rows())
        .map_collect(|&z, row| row.iter().copied().fold(z, f64::min));
    // `z == min` gives 0 even for infinite rewards (where `z − min` would be NaN).
    let regret = ndarray::Zip::from(&reward).and(&min).map_collect(|&z, &m| if z == m { 0.0 } else { z - m });
    Ok((regret, min))
}

/// One CCER step for a batch: the regret, the neighbourhood minimum and `R(z, a)`.
#[derive(Debug, Clone, PartialEq)]
pub struct CcerStep {
    /// `R(z, a) − min_{s ∈ N(z) ∪ {z}} R(s, a)`, `[N]`.
    pub regret: Array1<f64>,
    /// The minimum reward over the neighbours and `z` itself, `[N]`.
    pub neighbour_min: Array1<f64>,
    /// `R(z, a)`: the env's reward when given, else the model's, `[N]`.
    pub observed: Array1<f64>,
}

/// The whole per-step CCER computation in one call: draw `K` neighbours of each
/// observation `[N, D]`, score them with `model` under the taken actions `[N, A]`,
/// and reduce. `R(z, a)` is `env_reward` when given, else `model`'s own; `z ∈ N(z)`
/// joins the minimum, so the regret is never negative.
pub fn ccer_step<T: ObsScalar, M: RewardModel + ?Sized>(
    sampler: &mut NeighbourhoodSampler,
    model: &M,
    obs: ArrayView2<T>,
    actions: ArrayView2<f64>,
    env_reward: Option<ArrayView1<f64>>,
) -> CoreResult<CcerStep> {
    let (n, k) = (obs.nrows(), sampler.k());
    if actions.nrows() != n {
        return Err(CoreError::shape("actions", format!("[{n}, A] (one action per observation)"), format!("{:?}", actions.shape())));
    }
    if let Some(r) = env_reward {
        if r.len() != n {
            return Err(CoreError::shape("env_reward", format!("[{n}]"), format!("[{}]", r.len())));
        }
    }
    // The neighbours are scored as float64 rows with one action row each: size both first.
    checked_size("k", "k * N * D (scored neighbours)", &[k, n, sampler.dim()], 8)?;
    checked_size("k", "k * N * A (repeated actions)", &[k, n, actions.ncols()], 8)?;
    let samples = sampler.sample(obs)?;
    let d = sampler.dim();
    let flat = Array2::from_shape_vec((n * k, d), samples.iter().map(|v| v.to_f64()).collect())
        .map_err(|e| CoreError::internal(format!("reshaping the samples: {e}")))?;
    let mut repeated = Array2::zeros((n * k, actions.ncols()));
    for (i, mut row) in repeated.outer_iter_mut().enumerate() {
        row.assign(&actions.row(i / k));
    }
    let scores = model.rewards_batch(flat.view(), repeated.view())?;
    let observed = match env_reward {
        Some(r) => r.to_owned(),
        None => model.rewards_batch(obs.mapv(|v| v.to_f64()).view(), actions)?,
    };
    let scores = scores.into_shape_with_order((n, k)).map_err(|e| CoreError::internal(format!("reshaping the scores: {e}")))?;
    let (regret, neighbour_min) = ccer_regret(observed.view(), scores.view())?;
    Ok(CcerStep { regret, neighbour_min, observed })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ball::{Ball, Mode, Norm};
    use ndarray::array;

    /// `R(s, a) = w·s + a`: linear, so the L∞ minimum sits at a corner.
    struct Linear(Vec<f64>);

    impl RewardModel for Linear {
        fn rewards_batch(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<Array1<f64>> {
            Ok(obs.outer_iter().zip(actions.outer_iter()).map(|(o, a)| o.iter().zip(&self.0).map(|(x, w)| x * w).sum::<f64>() + a[0]).collect())
        }
    }

    #[test]
    fn fused_step_matches_the_closed_form() {
        let ball = Ball::new(Norm::Linf, vec![0.1]).unwrap_or_else(|e| unreachable!("{e}"));
        let mut s = NeighbourhoodSampler::new(ball, 16, Mode::Sign, false, vec![-5.0; 2], vec![5.0; 2], 3)
            .unwrap_or_else(|e| unreachable!("{e}"));
        let model = Linear(vec![1.0, -2.0]);
        let obs = array![[0.5f32, 0.25], [0.0, 0.0]];
        let step = ccer_step(&mut s, &model, obs.view(), array![[1.0], [0.0]].view(), None).unwrap_or_else(|e| unreachable!("{e}"));
        // Worst corner: w·z − eps·‖w‖₁ = w·z − 0.3.
        for (r, o) in step.regret.iter().zip(step.observed.iter()) {
            assert!((r - 0.3).abs() < 1e-6, "{r}");
            assert!(o.is_finite());
        }
        assert!((step.observed[0] - (0.5 - 0.5 + 1.0)).abs() < 1e-12);
        let with_env = ccer_step(&mut s, &model, obs.view(), array![[1.0], [0.0]].view(), Some(array![10.0, 10.0].view()))
            .unwrap_or_else(|e| unreachable!("{e}"));
        assert!(with_env.regret.iter().all(|r| *r > 9.0));
        assert!(matches!(
            ccer_step(&mut s, &model, obs.view(), array![[1.0]].view(), None),
            Err(CoreError::Shape { arg: "actions", .. })
        ));
    }

    #[test]
    fn regret_is_reward_minus_neighbour_minimum() {
        let (regret, min) = ccer_regret(array![1.0, 0.5].view(), array![[0.9, 0.2, 1.1], [0.5, 0.6, 0.7]].view())
            .unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(min, array![0.2, 0.5]);
        assert!((regret[0] - 0.8).abs() < 1e-12 && regret[1].abs() < 1e-12);
        assert!(matches!(ccer_regret(array![1.0].view(), array![[f64::NAN]].view()), Err(CoreError::InvalidValue { arg: "neighbour_rewards", .. })));
        assert!(matches!(ccer_regret(array![f64::NAN].view(), array![[1.0]].view()), Err(CoreError::InvalidValue { arg: "reward", .. })));
        assert!(matches!(ccer_regret(array![1.0, 2.0].view(), array![[1.0]].view()), Err(CoreError::Shape { .. })));
        assert!(ccer_regret(array![1.0].view(), ndarray::Array2::<f64>::zeros((1, 0)).view()).is_err());
    }

    /// `z` counts in the minimum: neighbours all better than `z` give regret 0, minimum `R(z)`.
    #[test]
    fn the_observed_state_joins_the_minimum() {
        let (regret, min) = ccer_regret(array![0.0, -1.0].view(), array![[1.0, 2.0], [-3.0, 5.0]].view())
            .unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(min, array![0.0, -3.0]);
        assert_eq!(regret, array![0.0, 2.0]);
        assert!(regret.iter().all(|r| *r >= 0.0));
    }
}
