//! MuJoCo locomotion rewards `R(s, a)` of Gymnasium's Hopper-v5, Walker2d-v5,
//! HalfCheetah-v5 and Ant-v5, computed from the observation and the action.
//!
//! The v5 envs pay, per step,
//!
//! ```text
//! r = forward_reward_weight · v_x + healthy_reward · [healthy]
//!     − ctrl_cost_weight · Σ a_j² − contact_cost_weight · Σ clip(f, range)²   (Ant only)
//! ```
//!
//! where `v_x` is the torso's x-displacement over the step divided by `dt` and
//! `[healthy]` and the contact forces `f` are those of the state after the step.
//! From an observation alone the oracle computes:
//!
//! - the control cost exactly;
//! - `[healthy]` and the contact cost exactly *as functions of the observed
//!   state* (z, pitch angle, joint state, `cfrc_ext`, all in the observation),
//!   i.e. of the state the agent acts on rather than the one after the step;
//! - the forward term with the observed `qvel[0]` (the x-velocity at the observed
//!   state) in place of the displacement over the step: an approximation.
//!
//! Observation layout (v5): `[qpos[skipped..], qvel, cfrc_ext[1..]]`, with
//! `skipped` = 1 (2-D bodies) or 2 (Ant) when
//! `exclude_current_positions_from_observation=True` (the default) and 0 when
//! False; the contact forces are present only for Ant with
//! `include_cfrc_ext_in_observation=True`. Hopper and Walker2d clip the observed
//! `qvel` to ±10, so their observed x-velocity saturates there.

use crate::error::{CoreError, CoreResult};
use ndarray::{s, Array1, ArrayView1, ArrayView2};
use std::ops::Range;
use std::str::FromStr;

/// Which body model (and so which reward terms and healthy checks) the env has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// Hopper-v5: planar root (x, z, pitch); healthy on z, angle and joint state.
    Hopper,
    /// Walker2d-v5: planar root (x, z, pitch); healthy on z and angle.
    Walker2d,
    /// HalfCheetah-v5: planar root; no healthy reward, no termination.
    HalfCheetah,
    /// Ant-v5: free root joint (x, y, z, quaternion); healthy on z; contact cost.
    Ant,
}

impl FromStr for Body {
    type Err = CoreError;
    fn from_str(s: &str) -> CoreResult<Self> {
        match s.to_ascii_lowercase().replace(['_', '-'], "").as_str() {
            "hopper" => Ok(Body::Hopper),
            "walker2d" | "walker" => Ok(Body::Walker2d),
            "halfcheetah" | "cheetah" => Ok(Body::HalfCheetah),
            "ant" => Ok(Body::Ant),
            _ => Err(CoreError::UnknownChoice {
                arg: "body",
                got: s.to_string(),
                choices: "'hopper', 'walker2d', 'halfcheetah', 'ant'",
            }),
        }
    }
}

impl Body {
    /// The name `FromStr` accepts.
    pub fn name(self) -> &'static str {
        match self {
            Body::Hopper => "hopper",
            Body::Walker2d => "walker2d",
            Body::HalfCheetah => "halfcheetah",
            Body::Ant => "ant",
        }
    }

    /// `(qpos, qvel)` coordinates of the root joint(s).
    fn root_dims(self) -> (usize, usize) {
        match self {
            Body::Ant => (7, 6),
            _ => (3, 3),
        }
    }

    /// Index in `qpos` of the torso height, where the reward needs it.
    fn z_qpos(self) -> Option<usize> {
        match self {
            Body::Hopper | Body::Walker2d => Some(1),
            Body::Ant => Some(2),
            Body::HalfCheetah => None,
        }
    }
}

/// Where the env's state lies in its observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObservationLayout {
    /// Leading `qpos` coordinates left out of the observation (the env's
    /// `observation_structure["skipped_qpos"]`: 1 or 2 by default, 0 when built
    /// with `exclude_current_positions_from_observation=False`).
    pub skipped_qpos: usize,
    /// `model.nq`.
    pub nq: usize,
    /// `model.nv`.
    pub nv: usize,
    /// Contact-force values appended after `qvel` (`observation_structure["cfrc_ext"]`;
    /// 78 for Ant-v5 by default, 0 when they are not observed).
    pub contact_forces: usize,
}

impl ObservationLayout {
    /// The v5 default layout of `body`.
    pub fn v5_default(body: Body) -> Self {
        let (skipped_qpos, nq, nv, contact_forces) = match body {
            Body::Hopper => (1, 6, 6, 0),
            Body::Walker2d | Body::HalfCheetah => (1, 9, 9, 0),
            Body::Ant => (2, 15, 14, 78),
        };
        ObservationLayout { skipped_qpos, nq, nv, contact_forces }
    }

    /// Width of one observation.
    pub fn obs_dim(&self) -> usize {
        self.nq - self.skipped_qpos + self.nv + self.contact_forces
    }

    /// Observation index of `qpos[i]` (`None` if it is skipped).
    fn qpos(&self, i: usize) -> Option<usize> {
        i.checked_sub(self.skipped_qpos)
    }

    /// Observation index of `qvel[i]`.
    fn qvel(&self, i: usize) -> usize {
        self.nq - self.skipped_qpos + i
    }
}

/// The env's reward configuration, as read from the env instance.
#[derive(Debug, Clone, PartialEq)]
pub struct LocomotionParams {
    /// The body model.
    pub body: Body,
    /// Where the state lies in the observation.
    pub layout: ObservationLayout,
    /// Width of one action (`model.nu`).
    pub action_dim: usize,
    /// Weight of the x-velocity.
    pub forward_reward_weight: f64,
    /// Weight of `Σ a²`.
    pub ctrl_cost_weight: f64,
    /// Paid per step while healthy (ignored for HalfCheetah).
    pub healthy_reward: f64,
    /// Torso height bounds (Hopper, Walker2d: open; Ant: closed).
    pub healthy_z_range: (f64, f64),
    /// Torso pitch bounds (Hopper, Walker2d; open).
    pub healthy_angle_range: (f64, f64),
    /// Bounds of `state_vector()[2:]` (Hopper; open).
    pub healthy_state_range: (f64, f64),
    /// Weight of the squared clipped contact forces (Ant).
    pub contact_cost_weight: f64,
    /// Clip range of the contact forces (Ant).
    pub contact_force_range: (f64, f64),
}

impl LocomotionParams {
    /// Gymnasium's v5 default configuration of `body`.
    pub fn v5_default(body: Body) -> Self {
        let layout = ObservationLayout::v5_default(body);
        let (action_dim, ctrl, healthy, z, angle) = match body {
            Body::Hopper => (3, 1e-3, 1.0, (0.7, f64::INFINITY), (-0.2, 0.2)),
            Body::Walker2d => (6, 1e-3, 1.0, (0.8, 2.0), (-1.0, 1.0)),
            Body::HalfCheetah => (6, 0.1, 0.0, (f64::NEG_INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::INFINITY)),
            Body::Ant => (8, 0.5, 1.0, (0.2, 1.0), (f64::NEG_INFINITY, f64::INFINITY)),
        };
        LocomotionParams {
            body,
            layout,
            action_dim,
            forward_reward_weight: 1.0,
            ctrl_cost_weight: ctrl,
            healthy_reward: healthy,
            healthy_z_range: z,
            healthy_angle_range: angle,
            healthy_state_range: (-100.0, 100.0),
            contact_cost_weight: if body == Body::Ant { 5e-4 } else { 0.0 },
            contact_force_range: (-1.0, 1.0),
        }
    }
}

/// The names of the reward's terms, in the order [`RewardTerms::columns`] gives them: the keys of
/// the bindings' `terms()` dict.
pub const TERM_NAMES: [&str; 4] = ["forward", "ctrl_cost", "healthy", "contact_cost"];

/// The reward split into the env's `info` terms, one value per row.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardTerms {
    /// `forward_reward_weight · v_x` (info `reward_forward`).
    pub forward: Array1<f64>,
    /// `ctrl_cost_weight · Σ a²`, positive (info `reward_ctrl` is its negative).
    pub ctrl_cost: Array1<f64>,
    /// `healthy_reward · [healthy]` (info `reward_survive`).
    pub healthy: Array1<f64>,
    /// `contact_cost_weight · Σ clip(f)²`, positive (info `reward_contact` is its negative).
    pub contact_cost: Array1<f64>,
}

impl RewardTerms {
    /// Each term with its name from [`TERM_NAMES`].
    pub fn columns(self) -> [(&'static str, Array1<f64>); 4] {
        let [f, c, h, k] = TERM_NAMES;
        [(f, self.forward), (c, self.ctrl_cost), (h, self.healthy), (k, self.contact_cost)]
    }

    /// `forward + healthy − ctrl_cost − contact_cost`, the env's order of terms.
    pub fn total(&self) -> Array1<f64> {
        &self.forward + &self.healthy - (&self.ctrl_cost + &self.contact_cost)
    }
}

/// One row's terms: `[forward, ctrl_cost, healthy, contact_cost]`.
type RowTerms = [f64; 4];

/// The analytic reward of one v5 locomotion env.
#[derive(Debug, Clone)]
pub struct LocomotionReward {
    params: LocomotionParams,
    x_velocity: usize,
    z: Option<usize>,
    angle: Option<usize>,
    state: Option<Range<usize>>,
    contact: Option<Range<usize>>,
}

fn check_weight(arg: &'static str, v: f64) -> CoreResult<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(CoreError::invalid(arg, format!("it is {v}: pass the env's finite weight")))
    }
}

fn check_range(arg: &'static str, (lo, hi): (f64, f64)) -> CoreResult<()> {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        Err(CoreError::invalid(arg, format!("it is ({lo}, {hi}): pass (low, high) with low <= high and no NaN")))
    } else {
        Ok(())
    }
}

impl LocomotionReward {
    /// The oracle of an env configured by `params`.
    pub fn new(params: LocomotionParams) -> CoreResult<Self> {
        let body = params.body;
        let layout = params.layout;
        let (root_q, root_v) = body.root_dims();
        if layout.nq < root_q || layout.nv < root_v {
            return Err(CoreError::invalid(
                "layout",
                format!(
                    "nq = {}, nv = {}: a {} model has at least {root_q} qpos and {root_v} qvel coordinates; pass the env's model.nq and model.nv",
                    layout.nq,
                    layout.nv,
                    body.name()
                ),
            ));
        }
        let width = layout.nq.checked_add(layout.nv).and_then(|w| w.checked_add(layout.contact_forces));
        if width.is_none_or(|w| w > crate::MAX_ELEMENTS) || params.action_dim > crate::MAX_ELEMENTS {
            return Err(CoreError::invalid(
                "layout",
                format!(
                    "nq + nv + contact_forces = {} + {} + {} and action_dim = {} must each be at most {}: pass the env's model sizes",
                    layout.nq,
                    layout.nv,
                    layout.contact_forces,
                    params.action_dim,
                    crate::MAX_ELEMENTS
                ),
            ));
        }
        let max_skip = body.z_qpos().unwrap_or(layout.nq);
        if layout.skipped_qpos > max_skip {
            return Err(CoreError::invalid(
                "skipped_qpos",
                format!(
                    "it is {}: the {} reward needs qpos[{max_skip}] in the observation, so at most {max_skip} leading qpos may be skipped; pass the env's observation_structure['skipped_qpos']",
                    layout.skipped_qpos,
                    body.name()
                ),
            ));
        }
        if body != Body::Ant && layout.contact_forces != 0 {
            return Err(CoreError::invalid(
                "contact_forces",
                format!("it is {}: only Ant observes contact forces; pass 0 for {}", layout.contact_forces, body.name()),
            ));
        }
        if body == Body::Ant && layout.contact_forces == 0 && params.contact_cost_weight != 0.0 {
            return Err(CoreError::invalid(
                "contact_forces",
                "the observation carries no contact forces (Ant-v5 built with include_cfrc_ext_in_observation=False), so the contact cost cannot be computed from it: build the env with include_cfrc_ext_in_observation=True, or with contact_cost_weight=0",
            ));
        }
        if params.action_dim == 0 {
            return Err(CoreError::invalid("action_dim", "it is 0: pass the env's action width (model.nu)"));
        }
        check_weight("forward_reward_weight", params.forward_reward_weight)?;
        check_weight("ctrl_cost_weight", params.ctrl_cost_weight)?;
        check_weight("healthy_reward", params.healthy_reward)?;
        check_weight("contact_cost_weight", params.contact_cost_weight)?;
        check_range("healthy_z_range", params.healthy_z_range)?;
        check_range("healthy_angle_range", params.healthy_angle_range)?;
        check_range("healthy_state_range", params.healthy_state_range)?;
        check_range("contact_force_range", params.contact_force_range)?;

        let planar = matches!(body, Body::Hopper | Body::Walker2d);
        let qvel_end = layout.qvel(layout.nv);
        Ok(LocomotionReward {
            x_velocity: layout.qvel(0),
            z: body.z_qpos().and_then(|i| layout.qpos(i)),
            angle: if planar { layout.qpos(2) } else { None },
            // Hopper's state_vector()[2:] = qpos[2:] ++ qvel.
            state: match (body, layout.qpos(2)) {
                (Body::Hopper, Some(start)) => Some(start..qvel_end),
                _ => None,
            },
            contact: if body == Body::Ant && layout.contact_forces > 0 {
                Some(qvel_end..qvel_end + layout.contact_forces)
            } else {
                None
            },
            params,
        })
    }

    /// The configuration.
    pub fn params(&self) -> &LocomotionParams {
        &self.params
    }

    /// Width of one observation.
    pub fn obs_dim(&self) -> usize {
        self.params.layout.obs_dim()
    }

    /// Width of one action.
    pub fn action_dim(&self) -> usize {
        self.params.action_dim
    }

    /// Rewards `[M]` of `obs [M, obs_dim]` and `actions [M, action_dim]`.
    pub fn rewards(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<Array1<f64>> {
        self.check(obs, actions)?;
        Ok((0..obs.nrows())
            .map(|i| {
                let [forward, ctrl, healthy, contact] = self.row_terms(obs.row(i), actions.row(i));
                forward + healthy - (ctrl + contact)
            })
            .collect())
    }

    /// The reward's terms per row (see [`RewardTerms`]); their total is [`Self::rewards`].
    pub fn terms(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<RewardTerms> {
        self.check(obs, actions)?;
        let m = obs.nrows();
        let mut t = RewardTerms {
            forward: Array1::zeros(m),
            ctrl_cost: Array1::zeros(m),
            healthy: Array1::zeros(m),
            contact_cost: Array1::zeros(m),
        };
        for i in 0..m {
            let [forward, ctrl, healthy, contact] = self.row_terms(obs.row(i), actions.row(i));
            t.forward[i] = forward;
            t.ctrl_cost[i] = ctrl;
            t.healthy[i] = healthy;
            t.contact_cost[i] = contact;
        }
        Ok(t)
    }

    fn check(&self, obs: ArrayView2<f64>, actions: ArrayView2<f64>) -> CoreResult<()> {
        let (d, a) = (self.obs_dim(), self.action_dim());
        if obs.ncols() != d {
            return Err(CoreError::shape(
                "obs",
                format!("[M, {d}] ({} observation width for this layout)", self.params.body.name()),
                format!("[{}, {}]", obs.nrows(), obs.ncols()),
            ));
        }
        if actions.ncols() != a || actions.nrows() != obs.nrows() {
            return Err(CoreError::shape(
                "actions",
                format!("[{}, {a}] (one {}-action per observation row)", obs.nrows(), self.params.body.name()),
                format!("[{}, {}]", actions.nrows(), actions.ncols()),
            ));
        }
        for (arg, x) in [("obs", obs), ("actions", actions)] {
            if let Some(((row, feature), v)) = x.indexed_iter().find(|(_, v)| !v.is_finite()) {
                return Err(CoreError::invalid(
                    arg,
                    format!("row {row}, feature {feature} is {v}: pass finite values"),
                ));
            }
        }
        Ok(())
    }

    fn row_terms(&self, obs: ArrayView1<f64>, action: ArrayView1<f64>) -> RowTerms {
        let p = &self.params;
        let forward = p.forward_reward_weight * obs[self.x_velocity];
        let ctrl = p.ctrl_cost_weight * action.iter().map(|a| a * a).sum::<f64>();
        // HalfCheetah pays no healthy reward: `is_healthy` is false for it.
        let healthy = if self.is_healthy(obs) { p.healthy_reward } else { 0.0 };
        let contact = match &self.contact {
            Some(r) => {
                let (lo, hi) = p.contact_force_range;
                p.contact_cost_weight * obs.slice(s![r.clone()]).iter().map(|f| f.clamp(lo, hi).powi(2)).sum::<f64>()
            }
            None => 0.0,
        };
        [forward, ctrl, healthy, contact]
    }

    /// The env's `is_healthy`, judged on the observed state.
    fn is_healthy(&self, obs: ArrayView1<f64>) -> bool {
        let p = &self.params;
        let open = |v: f64, (lo, hi): (f64, f64)| lo < v && v < hi;
        let z = self.z.map(|i| obs[i]);
        match p.body {
            Body::HalfCheetah => false,
            // Inputs are checked finite, so Ant's `isfinite(state)` holds.
            Body::Ant => z.is_some_and(|z| p.healthy_z_range.0 <= z && z <= p.healthy_z_range.1),
            Body::Hopper | Body::Walker2d => {
                let z_ok = z.is_some_and(|z| open(z, p.healthy_z_range));
                let angle_ok = self.angle.is_some_and(|i| open(obs[i], p.healthy_angle_range));
                let state_ok = match &self.state {
                    Some(r) => obs.slice(s![r.clone()]).iter().all(|&v| open(v, p.healthy_state_range)),
                    None => true,
                };
                z_ok && angle_ok && state_ok
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{array, Array2};

    fn oracle(params: LocomotionParams) -> LocomotionReward {
        LocomotionReward::new(params).unwrap_or_else(|e| unreachable!("{e}"))
    }

    fn one(o: &LocomotionReward, obs: Vec<f64>, act: Vec<f64>) -> f64 {
        let obs = Array2::from_shape_vec((1, obs.len()), obs).unwrap_or_else(|e| unreachable!("{e}"));
        let act = Array2::from_shape_vec((1, act.len()), act).unwrap_or_else(|e| unreachable!("{e}"));
        o.rewards(obs.view(), act.view()).unwrap_or_else(|e| unreachable!("{e}"))[0]
    }

    /// Hopper observation [z, angle, thigh, leg, foot, vx, vz, vangle, vthigh, vleg, vfoot].
    fn hopper_obs(z: f64, angle: f64, vx: f64) -> Vec<f64> {
        vec![z, angle, 0.1, -0.1, 0.05, vx, 0.0, 0.3, -0.2, 0.1, 0.0]
    }

    #[test]
    fn hopper_healthy_by_hand() {
        let o = oracle(LocomotionParams::v5_default(Body::Hopper));
        assert_eq!(o.obs_dim(), 11);
        // 1.0 * 0.5 + 1.0 - 1e-3 * (0.25 + 1 + 0.04) = 1.49871
        let r = one(&o, hopper_obs(1.25, 0.05, 0.5), vec![0.5, -1.0, 0.2]);
        assert!((r - 1.49871).abs() < 1e-12, "{r}");
    }

    #[test]
    fn hopper_unhealthy_on_each_check() {
        let o = oracle(LocomotionParams::v5_default(Body::Hopper));
        let a = vec![0.0, 0.0, 0.0];
        // z at the open bound 0.7, angle past 0.2, a joint past the state range.
        assert!((one(&o, hopper_obs(0.7, 0.0, 2.0), a.clone()) - 2.0).abs() < 1e-12);
        assert!((one(&o, hopper_obs(1.2, 0.2, 2.0), a.clone()) - 2.0).abs() < 1e-12);
        assert!((one(&o, hopper_obs(1.2, -0.21, 2.0), a.clone()) - 2.0).abs() < 1e-12);
        let mut p = LocomotionParams::v5_default(Body::Hopper);
        p.healthy_state_range = (-0.25, 0.25);
        let o = oracle(p);
        // vangle = 0.3 is outside (-0.25, 0.25); the root z (index 0) is not part of the state check.
        assert!((one(&o, hopper_obs(1.2, 0.0, 0.2), a.clone()) - 0.2).abs() < 1e-12);
        let mut obs = hopper_obs(1.2, 0.0, 0.2);
        obs[7] = 0.0; // vangle back inside: every state coordinate in (-0.25, 0.25), z excluded
        assert!((one(&o, obs, a) - 1.2).abs() < 1e-12);
    }

    #[test]
    fn walker_weights_by_hand() {
        let mut p = LocomotionParams::v5_default(Body::Walker2d);
        p.forward_reward_weight = 2.0;
        p.ctrl_cost_weight = 0.01;
        p.healthy_reward = 5.0;
        let o = oracle(p);
        let mut obs = vec![0.0; 17];
        obs[0] = 1.3; // z
        obs[1] = -0.9; // angle in (-1, 1)
        obs[8] = -0.75; // vx
        // 2 * -0.75 + 5 - 0.01 * 6 = 3.44
        let r = one(&o, obs.clone(), vec![1.0; 6]);
        assert!((r - 3.44).abs() < 1e-12, "{r}");
        obs[0] = 2.0; // z at the open upper bound: unhealthy
        let r = one(&o, obs, vec![1.0; 6]);
        assert!((r - (-1.56)).abs() < 1e-12, "{r}");
    }

    #[test]
    fn halfcheetah_has_no_healthy_term() {
        let o = oracle(LocomotionParams::v5_default(Body::HalfCheetah));
        let mut obs = vec![0.0; 17];
        obs[8] = 3.0;
        // 3 - 0.1 * (6 * 0.25) = 2.85
        let r = one(&o, obs, vec![0.5; 6]);
        assert!((r - 2.85).abs() < 1e-12, "{r}");
    }

    #[test]
    fn ant_contact_cost_clipped_and_closed_z_range() {
        let o = oracle(LocomotionParams::v5_default(Body::Ant));
        assert_eq!(o.obs_dim(), 105);
        let mut obs = vec![0.0; 105];
        obs[0] = 1.0; // z at the closed upper bound: healthy
        obs[13] = 0.4; // qvel[0]
        obs[27] = 3.0; // clipped to 1
        obs[28] = -0.5;
        obs[104] = -2.0; // clipped to -1
        let act = vec![0.5; 8];
        // 0.4 + 1 - 0.5 * 8 * 0.25 - 5e-4 * (1 + 0.25 + 1) = 0.398875
        let r = one(&o, obs.clone(), act.clone());
        assert!((r - 0.398875).abs() < 1e-12, "{r}");
        obs[0] = 1.0 + 1e-9;
        let r = one(&o, obs, act);
        assert!((r - (-0.601125)).abs() < 1e-12, "{r}");
    }

    #[test]
    fn positions_included_shift_the_indices() {
        let mut p = LocomotionParams::v5_default(Body::Hopper);
        p.layout.skipped_qpos = 0;
        let o = oracle(p);
        assert_eq!(o.obs_dim(), 12);
        let mut obs = vec![100.0]; // x position, unused
        obs.extend(hopper_obs(1.25, 0.05, 0.5));
        let r = one(&o, obs, vec![0.5, -1.0, 0.2]);
        assert!((r - 1.49871).abs() < 1e-12, "{r}");

        let mut p = LocomotionParams::v5_default(Body::Ant);
        p.layout.skipped_qpos = 0;
        let o = oracle(p);
        assert_eq!(o.obs_dim(), 107);
        let mut obs = vec![0.0; 107];
        obs[2] = 0.5; // z
        obs[15] = -1.5; // qvel[0]
        let r = one(&o, obs, vec![0.0; 8]);
        assert!((r - (-0.5)).abs() < 1e-12, "{r}");
    }

    #[test]
    fn terms_add_up_to_rewards() {
        let o = oracle(LocomotionParams::v5_default(Body::Ant));
        let obs = Array2::from_shape_fn((5, 105), |(i, j)| ((i * 105 + j) as f64 * 0.37).sin());
        let act = Array2::from_shape_fn((5, 8), |(i, j)| ((i * 8 + j) as f64 * 0.11).cos());
        let r = o.rewards(obs.view(), act.view()).unwrap_or_else(|e| unreachable!("{e}"));
        let t = o.terms(obs.view(), act.view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(r, t.total());
        assert!(t.contact_cost.iter().all(|&c| c > 0.0));
    }

    #[test]
    fn shapes_and_values_are_checked() {
        let o = oracle(LocomotionParams::v5_default(Body::Hopper));
        let obs = Array2::<f64>::zeros((2, 11));
        let bad_obs = Array2::<f64>::zeros((2, 12));
        let act = Array2::<f64>::zeros((2, 3));
        assert!(matches!(o.rewards(bad_obs.view(), act.view()), Err(CoreError::Shape { arg: "obs", .. })));
        let bad_act = Array2::<f64>::zeros((2, 4));
        assert!(matches!(o.rewards(obs.view(), bad_act.view()), Err(CoreError::Shape { arg: "actions", .. })));
        let short_act = Array2::<f64>::zeros((1, 3));
        assert!(matches!(o.rewards(obs.view(), short_act.view()), Err(CoreError::Shape { arg: "actions", .. })));
        let mut nan_obs = obs.clone();
        nan_obs[[1, 4]] = f64::NAN;
        assert!(matches!(o.rewards(nan_obs.view(), act.view()), Err(CoreError::InvalidValue { arg: "obs", .. })));
        let empty = o.rewards(Array2::<f64>::zeros((0, 11)).view(), Array2::<f64>::zeros((0, 3)).view());
        assert_eq!(empty.map(|r| r.len()), Ok(0));
    }

    #[test]
    fn bad_params_are_refused() {
        let mut p = LocomotionParams::v5_default(Body::Ant);
        p.layout.contact_forces = 0;
        assert!(matches!(LocomotionReward::new(p.clone()), Err(CoreError::InvalidValue { arg: "contact_forces", .. })));
        p.contact_cost_weight = 0.0;
        let o = oracle(p);
        assert_eq!(o.obs_dim(), 27);

        let mut p = LocomotionParams::v5_default(Body::Walker2d);
        p.layout.skipped_qpos = 2;
        assert!(matches!(LocomotionReward::new(p), Err(CoreError::InvalidValue { arg: "skipped_qpos", .. })));
        let mut p = LocomotionParams::v5_default(Body::Hopper);
        p.healthy_z_range = (1.0, 0.5);
        assert!(matches!(LocomotionReward::new(p), Err(CoreError::InvalidValue { arg: "healthy_z_range", .. })));
        let mut p = LocomotionParams::v5_default(Body::Hopper);
        p.ctrl_cost_weight = f64::NAN;
        assert!(matches!(LocomotionReward::new(p), Err(CoreError::InvalidValue { arg: "ctrl_cost_weight", .. })));
        let mut p = LocomotionParams::v5_default(Body::HalfCheetah);
        p.layout.contact_forces = 6;
        assert!(matches!(LocomotionReward::new(p), Err(CoreError::InvalidValue { arg: "contact_forces", .. })));
        let mut p = LocomotionParams::v5_default(Body::Ant);
        p.layout.nv = 5;
        assert!(matches!(LocomotionReward::new(p), Err(CoreError::InvalidValue { arg: "layout", .. })));
        assert!(matches!("humanoid".parse::<Body>(), Err(CoreError::UnknownChoice { arg: "body", .. })));
        assert_eq!("Half_Cheetah".parse::<Body>(), Ok(Body::HalfCheetah));
    }

    #[test]
    fn batch_rows_are_independent() {
        let o = oracle(LocomotionParams::v5_default(Body::Hopper));
        let obs = array![
            [1.25, 0.05, 0.1, -0.1, 0.05, 0.5, 0.0, 0.3, -0.2, 0.1, 0.0],
            [0.5, 0.05, 0.1, -0.1, 0.05, -1.0, 0.0, 0.3, -0.2, 0.1, 0.0]
        ];
        let act = array![[0.5, -1.0, 0.2], [0.0, 0.0, 0.0]];
        let r = o.rewards(obs.view(), act.view()).unwrap_or_else(|e| unreachable!("{e}"));
        assert!((r[0] - 1.49871).abs() < 1e-12 && (r[1] - (-1.0)).abs() < 1e-12, "{r}");
    }
}
