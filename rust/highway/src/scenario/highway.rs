//! `highway-v0` (`HighwayEnv`) and `highway-fast-v0` (`HighwayEnvFast`).

use crate::env::{abstract_default_config, boolean, int, num, Core};
use crate::error::{HighwayError, Result};
use crate::geom::{clip, lmap};
use crate::network::RoadNetwork;
use crate::road::Road;
use crate::spawn::{create_random, near_split};
use crate::value::{Dict, Value};
use crate::vehicle::Vehicle;
use std::sync::Arc;

/// The config keys `HighwayEnv` adds (plus `on_road_reward`, read by `_reward` through
/// `config.get`).
pub const KEYS: [&str; 17] = [
    "lanes_count",
    "vehicles_count",
    "controlled_vehicles",
    "initial_lane_id",
    "duration",
    "ego_spacing",
    "vehicles_density",
    "collision_reward",
    "right_lane_reward",
    "high_speed_reward",
    "lane_change_reward",
    "reward_speed_range",
    "normalize_reward",
    "offroad_terminal",
    "on_road_reward",
    "observation",
    "action",
];

/// `HighwayEnv.default_config()` (`fast`: `HighwayEnvFast`'s).
pub fn default_config(fast: bool) -> Dict {
    let mut c = abstract_default_config();
    let mut set = |k: &str, v: Value| c.set(k, v);
    set("observation", Value::Dict(crate::value::dict([("type", Value::s("Kinematics"))])));
    set("action", Value::Dict(crate::value::dict([("type", Value::s("DiscreteMetaAction"))])));
    set("lanes_count", Value::Int(4));
    set("vehicles_count", Value::Int(50));
    set("controlled_vehicles", Value::Int(1));
    set("initial_lane_id", Value::None);
    set("duration", Value::Int(40));
    set("ego_spacing", Value::Int(2));
    set("vehicles_density", Value::Int(1));
    set("collision_reward", Value::Int(-1));
    set("right_lane_reward", Value::f(0.1));
    set("high_speed_reward", Value::f(0.4));
    set("lane_change_reward", Value::Int(0));
    set("reward_speed_range", Value::List(vec![Value::Int(20), Value::Int(30)]));
    set("normalize_reward", Value::Bool(true));
    set("offroad_terminal", Value::Bool(false));
    if fast {
        set("simulation_frequency", Value::Int(5));
        set("lanes_count", Value::Int(3));
        set("vehicles_count", Value::Int(20));
        set("duration", Value::Int(30));
        set("ego_spacing", Value::f(1.5));
    }
    c
}

/// `HighwayEnv`'s parameters.
#[derive(Clone, Debug)]
pub struct Highway {
    pub fast: bool,
    pub lanes_count: usize,
    pub vehicles_count: usize,
    pub controlled_vehicles: usize,
    pub initial_lane_id: Option<usize>,
    pub duration: f64,
    pub ego_spacing: f64,
    pub vehicles_density: f64,
    pub collision_reward: f64,
    pub right_lane_reward: f64,
    pub high_speed_reward: f64,
    pub on_road_reward: f64,
    pub reward_speed_range: [f64; 2],
    pub normalize_reward: bool,
    pub offroad_terminal: bool,
    network: Arc<RoadNetwork>,
}

impl Highway {
    pub fn new(fast: bool, cfg: &Dict) -> Result<Self> {
        let lanes_count = int(cfg, "lanes_count", 1)? as usize;
        let initial_lane_id = match cfg.get("initial_lane_id") {
            None | Some(Value::None) => None,
            Some(Value::Int(i)) if *i >= 0 && (*i as usize) < lanes_count => Some(*i as usize),
            Some(_) => {
                return Err(HighwayError::config("initial_lane_id", "initial_lane_id must be None or an int in [0, lanes_count)"))
            }
        };
        let reward_speed_range = match cfg.get("reward_speed_range").and_then(|v| v.as_list()) {
            Some([a, b]) => match (a.as_f64(), b.as_f64()) {
                (Some(a), Some(b)) => [a, b],
                _ => return Err(HighwayError::config("reward_speed_range", "reward_speed_range must be [min, max]")),
            },
            _ => return Err(HighwayError::config("reward_speed_range", "reward_speed_range must be [min, max]")),
        };
        let vehicles_density = num(cfg, "vehicles_density")?;
        if vehicles_density == 0.0 {
            return Err(HighwayError::config("vehicles_density", "vehicles_density must not be 0"));
        }
        num(cfg, "lane_change_reward")?;
        let on_road_reward = match cfg.get("on_road_reward") {
            None => 0.0,
            Some(_) => num(cfg, "on_road_reward")?,
        };
        let network = Arc::new(RoadNetwork::straight_road_network(lanes_count, 0.0, 10000.0, 0.0, 30.0, ("0", "1"), None));
        Ok(Self {
            fast,
            lanes_count,
            vehicles_count: int(cfg, "vehicles_count", 0)? as usize,
            controlled_vehicles: int(cfg, "controlled_vehicles", 1)? as usize,
            initial_lane_id,
            duration: num(cfg, "duration")?,
            ego_spacing: num(cfg, "ego_spacing")?,
            vehicles_density,
            collision_reward: num(cfg, "collision_reward")?,
            right_lane_reward: num(cfg, "right_lane_reward")?,
            high_speed_reward: num(cfg, "high_speed_reward")?,
            on_road_reward,
            reward_speed_range,
            normalize_reward: boolean(cfg, "normalize_reward")?,
            offroad_terminal: boolean(cfg, "offroad_terminal")?,
            network,
        })
    }

    pub fn empty_road(&self, connected_lanes: bool) -> Road {
        Road::new(self.network.clone(), connected_lanes)
    }

    /// `_create_road()` then `_create_vehicles()`.
    pub fn reset(&mut self, core: &mut Core) {
        core.road = self.empty_road(core.connected_lanes);
        core.controlled.clear();
        let net = self.network.clone();
        for others in near_split(self.vehicles_count, self.controlled_vehicles) {
            let (pos, heading, speed, _) =
                create_random(&core.road, &mut core.rng, Some(25.0), None, None, self.initial_lane_id, self.ego_spacing);
            let ego = Vehicle::new_mdp(&net, pos, heading, speed, None, None, core.action.target_speeds.clone(), None);
            core.controlled.push(core.road.vehicles.len());
            core.road.vehicles.push(ego);
            for _ in 0..others {
                let (pos, heading, speed, _) =
                    create_random(&core.road, &mut core.rng, None, None, None, None, 1.0 / self.vehicles_density);
                let mut v = Vehicle::new_idm(&net, &core.idm, pos, heading, speed, None, None, None, true, None);
                let d = core.rng.uniform(core.idm.delta_range[0], core.idm.delta_range[1]);
                if let crate::vehicle::Class::Idm { delta, .. } = &mut v.class {
                    *delta = d;
                }
                core.road.vehicles.push(v);
            }
        }
        if self.fast {
            for (i, v) in core.road.vehicles.iter_mut().enumerate() {
                if !core.controlled.contains(&i) {
                    v.check_collisions = false;
                }
            }
        }
    }

    /// `HighwayEnv._rewards(action)`.
    pub fn rewards(&self, core: &Core, _action: Option<i64>) -> Vec<(&'static str, f64)> {
        let net = &*core.road.network;
        let ego = core.ego();
        let neighbours = net.road_len(ego.lane_index.from, ego.lane_index.to);
        let lane = ego.target_lane_index.id as f64;
        let forward_speed = ego.speed * ego.heading.cos();
        let scaled_speed = lmap(forward_speed, self.reward_speed_range, [0.0, 1.0]);
        let denom = (neighbours as i64 - 1).max(1) as f64;
        vec![
            ("collision_reward", if ego.crashed { 1.0 } else { 0.0 }),
            ("right_lane_reward", lane / denom),
            ("high_speed_reward", clip(scaled_speed, 0.0, 1.0)),
            ("on_road_reward", if ego.on_road(net) { 1.0 } else { 0.0 }),
        ]
    }

    /// `HighwayEnv._reward(action)`.
    pub fn reward(&self, _core: &Core, rewards: &[(&'static str, f64)]) -> f64 {
        let (mut reward, on_road) = super::weighted_sum(rewards, |name| match name {
            "collision_reward" => self.collision_reward,
            "right_lane_reward" => self.right_lane_reward,
            "high_speed_reward" => self.high_speed_reward,
            "on_road_reward" => self.on_road_reward,
            _ => 0.0,
        });
        if self.normalize_reward {
            reward = lmap(reward, [self.collision_reward, self.high_speed_reward + self.right_lane_reward], [0.0, 1.0]);
        }
        reward * on_road
    }

    /// `HighwayEnv._is_terminated()`.
    pub fn terminated(&self, core: &Core) -> bool {
        let ego = core.ego();
        ego.crashed || (self.offroad_terminal && !ego.on_road(&core.road.network))
    }

    /// `HighwayEnv._is_truncated()`.
    pub fn truncated(&self, core: &Core) -> bool {
        core.time >= self.duration
    }
}
