//! Analytic reward oracles `R(s, a)`: rewards of states the env is not in,
//! computed from observation and action alone.

pub mod dmc;
pub mod highway;
pub mod mujoco;

use crate::error::{CoreError, CoreResult};
use ndarray::{Array1, ArrayView2};

/// A reward function of (observation, action) batches, as the fused CCER step needs it.
pub trait RewardModel: Sync {
    /// Rewards `[M]` of flattened observations `[M, D]` and actions `[M, A]`
    /// (discrete actions as one column of codes).
    fn rewards_batch(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<Array1<f64>>;
}

impl RewardModel for mujoco::LocomotionReward {
    fn rewards_batch(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<Array1<f64>> {
        self.rewards(obs, actions)
    }
}

impl RewardModel for highway::HighwayReward {
    fn rewards_batch(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<Array1<f64>> {
        if actions.ncols() != 1 {
            return Err(CoreError::shape("actions", "[M, 1] discrete action codes", format!("{:?}", actions.shape())));
        }
        self.rewards(obs, actions.column(0))
    }
}

impl RewardModel for dmc::DmcReward {
    fn rewards_batch(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<Array1<f64>> {
        self.rewards(obs, actions)
    }
}
