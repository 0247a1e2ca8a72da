//! Scenario dispatch: one variant per highway-env env class. Each scenario module provides its
//! default config, the config keys it owns, its road and vehicles (`_reset`), rewards,
//! termination, info keys and per-frame / per-step hooks. To add one (e.g. `merge.rs`): write
//! the module with the same functions as [`highway`], add a variant here and a line in each
//! `match` below, and its ids in [`Scenario::IDS`].

pub mod highway;
pub mod intersection;
pub mod merge;
pub mod regulation;
pub mod roundabout;

use crate::env::Core;
use crate::error::{HighwayError, Result};
use crate::road::Road;
use crate::value::{Dict, Value};
use crate::vehicle::IdmParams;

/// `sum(config.get(name, 0) * reward for name, reward in rewards.items())` over a `_rewards` dict, in
/// its order (`weight` gives the config weight of a name, 0 for none), and the value of its
/// `on_road_reward` term (1 when it has none), which highway's and roundabout's `_reward` multiply by.
pub fn weighted_sum(rewards: &[(&'static str, f64)], weight: impl Fn(&str) -> f64) -> (f64, f64) {
    let mut reward = 0.0;
    let mut on_road = 1.0;
    for &(name, r) in rewards {
        if name == "on_road_reward" {
            on_road = r;
        }
        reward += weight(name) * r;
    }
    (reward, on_road)
}

/// The scenario of an env and its parsed parameters.
#[derive(Clone, Debug)]
pub enum Scenario {
    /// `highway-v0` (`HighwayEnv`) and `highway-fast-v0` (`HighwayEnvFast`).
    Highway(highway::Highway),
    /// `merge-v0` (`MergeEnv`).
    Merge(merge::Merge),
    /// `roundabout-v0` (`RoundaboutEnv`).
    Roundabout(roundabout::Roundabout),
    /// `intersection-v0` (`IntersectionEnv`).
    Intersection(intersection::Intersection),
}

impl Scenario {
    /// The env ids implemented.
    pub const IDS: &'static [&'static str] = &["highway-v0", "highway-fast-v0", "merge-v0", "roundabout-v0", "intersection-v0"];

    fn unsupported(env_id: &str) -> HighwayError {
        HighwayError::config(
            "env_id",
            format!("env id {env_id:?} is not implemented by the Rust twin (implemented: {:?})", Self::IDS),
        )
    }

    /// `<EnvClass>.default_config()`.
    pub fn default_config(env_id: &str) -> Result<Dict> {
        match env_id {
            "highway-v0" | "highway-fast-v0" => Ok(highway::default_config(env_id == "highway-fast-v0")),
            "merge-v0" => Ok(merge::default_config()),
            "roundabout-v0" => Ok(roundabout::default_config()),
            "intersection-v0" => Ok(intersection::default_config()),
            _ => Err(Self::unsupported(env_id)),
        }
    }

    /// Parses the scenario's config keys.
    pub fn new(env_id: &str, cfg: &Dict) -> Result<Self> {
        match env_id {
            "highway-v0" | "highway-fast-v0" => Ok(Self::Highway(highway::Highway::new(env_id == "highway-fast-v0", cfg)?)),
            "merge-v0" => Ok(Self::Merge(merge::Merge::new(cfg)?)),
            "roundabout-v0" => Ok(Self::Roundabout(roundabout::Roundabout::new(cfg)?)),
            "intersection-v0" => Ok(Self::Intersection(intersection::Intersection::new(cfg)?)),
            _ => Err(Self::unsupported(env_id)),
        }
    }

    /// Whether `key` is one of the scenario's own config keys.
    pub fn knows_key(&self, key: &str) -> bool {
        match self {
            Self::Highway(_) => highway::KEYS.contains(&key),
            Self::Merge(_) => merge::KEYS.contains(&key),
            Self::Roundabout(_) => roundabout::KEYS.contains(&key),
            Self::Intersection(_) => intersection::KEYS.contains(&key),
        }
    }

    /// The IDM class constants in effect for this env.
    pub fn idm_params(&self) -> IdmParams {
        match self {
            Self::Highway(_) => IdmParams::default(),
            Self::Merge(_) => IdmParams::default(),
            Self::Roundabout(_) => IdmParams::default(),
            Self::Intersection(_) => intersection::idm_params(),
        }
    }

    /// A road with the scenario's network and no vehicles.
    pub fn empty_road(&self, connected_lanes: bool) -> Road {
        match self {
            Self::Highway(h) => h.empty_road(connected_lanes),
            Self::Merge(m) => m.empty_road(connected_lanes),
            Self::Roundabout(r) => r.empty_road(connected_lanes),
            Self::Intersection(i) => i.empty_road(connected_lanes),
        }
    }

    /// `_reset()`: builds the road and vehicles, drawing from `core.rng`.
    pub fn reset(&mut self, core: &mut Core) {
        match self {
            Self::Highway(h) => h.reset(core),
            Self::Merge(m) => m.reset(core),
            Self::Roundabout(r) => r.reset(core),
            Self::Intersection(i) => i.reset(core),
        }
    }

    /// Before each simulation frame's `road.act()` (after the ego's action).
    pub fn before_frame(&mut self, _core: &mut Core) {}

    /// After each simulation frame's `road.act()`, before its `road.step(dt)` (intersection's
    /// `RegulatedRoad.step` enforces its road rules here).
    pub fn before_road_step(&mut self, core: &mut Core, dt: f64) {
        if let Self::Intersection(i) = self {
            i.before_road_step(core, dt);
        }
    }

    /// After each simulation frame's `road.step(dt)`.
    pub fn after_frame(&mut self, _core: &mut Core) {}

    /// After `AbstractEnv.step` computed obs, reward and info (intersection spawns here).
    pub fn after_step(&mut self, core: &mut Core) {
        if let Self::Intersection(i) = self {
            i.after_step(core);
        }
    }

    /// `_rewards(action)`.
    pub fn rewards(&self, core: &Core, action: Option<i64>) -> Vec<(&'static str, f64)> {
        match self {
            Self::Highway(h) => h.rewards(core, action),
            Self::Merge(m) => m.rewards(core, action),
            Self::Roundabout(r) => r.rewards(core, action),
            Self::Intersection(i) => i.rewards(core, action),
        }
    }

    /// `_reward(action)` from the `_rewards` dict.
    pub fn reward(&self, core: &Core, rewards: &[(&'static str, f64)]) -> f64 {
        match self {
            Self::Highway(h) => h.reward(core, rewards),
            Self::Merge(m) => m.reward(core, rewards),
            Self::Roundabout(r) => r.reward(core, rewards),
            Self::Intersection(i) => i.reward(core, rewards),
        }
    }

    pub fn terminated(&self, core: &Core) -> bool {
        match self {
            Self::Highway(h) => h.terminated(core),
            Self::Merge(m) => m.terminated(core),
            Self::Roundabout(r) => r.terminated(core),
            Self::Intersection(i) => i.terminated(core),
        }
    }

    pub fn truncated(&self, core: &Core) -> bool {
        match self {
            Self::Highway(h) => h.truncated(core),
            Self::Merge(m) => m.truncated(core),
            Self::Roundabout(r) => r.truncated(core),
            Self::Intersection(i) => i.truncated(core),
        }
    }

    /// Env-specific `info` keys beyond speed, crashed, action and rewards.
    pub fn info_extra(&self, core: &Core) -> Vec<(&'static str, Value)> {
        match self {
            Self::Intersection(i) => i.info_extra(core),
            _ => Vec::new(),
        }
    }

    /// Scenario-specific state keys (intersection's `regulation`), appended by `state::export`.
    pub fn export_state(&self) -> Vec<(&'static str, Value)> {
        match self {
            Self::Intersection(i) => i.export_state(),
            _ => Vec::new(),
        }
    }

    /// Loads the scenario-specific state keys, after `state::import` loaded the rest into `core`.
    pub fn import_state(&mut self, core: &Core, state: &Dict) -> Result<()> {
        match self {
            Self::Intersection(i) => i.import_state(core, state),
            _ => Ok(()),
        }
    }
}
