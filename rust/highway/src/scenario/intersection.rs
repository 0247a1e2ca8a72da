//! `intersection-v0` (`IntersectionEnv`): a 4-way intersection of straight and circular lanes
//! with priorities, on a [`Regulation`] road (highway-env's `RegulatedRoad`); vehicles spawn at
//! reset (after a 3 s warm-up) and after every step, and leave at the exits.
//!
//! highway-env's `_make_vehicles` sets `IDMVehicle.DISTANCE_WANTED = 7`,
//! `COMFORT_ACC_MAX = 6` and `COMFORT_ACC_MIN = -3` on the class, for the whole process; the
//! twin carries them as this env's [`IdmParams`] (and the state's `idm`), so other twins keep
//! theirs.

use super::regulation::{period, Regulation};
use crate::env::{abstract_default_config, boolean, int, num, Core};
use crate::error::{HighwayError, Result};
use crate::geom::{clip, lmap, norm, sub, V2};
use crate::lane::{Lane, LaneOptions, LineType, DEFAULT_WIDTH};
use crate::network::RoadNetwork;
use crate::road::Road;
use crate::value::{dict, Dict, Value};
use crate::vehicle::{speed_to_index, Class, IdmParams, Vehicle, LENGTH};
use std::f64::consts::PI;
use std::sync::Arc;

/// The config keys `IntersectionEnv` adds (plus `on_road_reward`, read by `_agent_reward`
/// through `config.get`).
pub const KEYS: [&str; 14] = [
    "observation",
    "action",
    "duration",
    "destination",
    "controlled_vehicles",
    "initial_vehicle_count",
    "spawn_probability",
    "collision_reward",
    "high_speed_reward",
    "arrived_reward",
    "reward_speed_range",
    "normalize_reward",
    "offroad_terminal",
    "on_road_reward",
];

/// `IntersectionEnv.default_config()`.
pub fn default_config() -> Dict {
    let mut c = abstract_default_config();
    let ints = |xs: &[i64]| Value::List(xs.iter().map(|&x| Value::Int(x)).collect());
    let observation = dict([
        ("type", Value::s("Kinematics")),
        ("vehicles_count", Value::Int(15)),
        ("features", Value::List(["presence", "x", "y", "vx", "vy", "cos_h", "sin_h"].map(Value::s).to_vec())),
        (
            "features_range",
            Value::Dict(dict([("x", ints(&[-100, 100])), ("y", ints(&[-100, 100])), ("vx", ints(&[-20, 20])), ("vy", ints(&[-20, 20]))])),
        ),
        ("absolute", Value::Bool(true)),
        ("flatten", Value::Bool(false)),
        ("observe_intentions", Value::Bool(false)),
    ]);
    let action = dict([
        ("type", Value::s("DiscreteMetaAction")),
        ("longitudinal", Value::Bool(true)),
        ("lateral", Value::Bool(false)),
        ("target_speeds", Value::List(vec![Value::Int(0), Value::f(4.5), Value::Int(9)])),
    ]);
    let mut set = |k: &str, v: Value| c.set(k, v);
    set("observation", Value::Dict(observation));
    set("action", Value::Dict(action));
    set("duration", Value::Int(13));
    set("destination", Value::s("o1"));
    set("controlled_vehicles", Value::Int(1));
    set("initial_vehicle_count", Value::Int(10));
    set("spawn_probability", Value::f(0.6));
    set("screen_width", Value::Int(600));
    set("screen_height", Value::Int(600));
    set("centering_position", Value::List(vec![Value::f(0.5), Value::f(0.6)]));
    set("scaling", Value::f(5.5 * 1.3));
    set("collision_reward", Value::Int(-5));
    set("high_speed_reward", Value::Int(1));
    set("arrived_reward", Value::Int(1));
    set("reward_speed_range", Value::List(vec![Value::f(7.0), Value::f(9.0)]));
    set("normalize_reward", Value::Bool(false));
    set("offroad_terminal", Value::Bool(false));
    c
}

/// `IntersectionEnv`'s parameters and the regulated road's state.
#[derive(Clone, Debug)]
pub struct Intersection {
    pub duration: f64,
    /// `config["destination"]` (`None` or `""`: drawn per ego, `"o" + integers(1, 4)`).
    pub destination: Option<String>,
    pub controlled_vehicles: usize,
    pub initial_vehicle_count: usize,
    pub spawn_probability: f64,
    pub collision_reward: f64,
    pub high_speed_reward: f64,
    pub arrived_reward: f64,
    /// Whether `arrived_reward` is a Python int (then `reward *= on_road` stays an int 0).
    arrived_reward_is_int: bool,
    pub on_road_reward: f64,
    pub reward_speed_range: [f64; 2],
    pub normalize_reward: bool,
    pub offroad_terminal: bool,
    /// `1 / simulation_frequency`.
    dt: f64,
    frequency: usize,
    /// The regulated road's frame counter and yielding flags.
    pub regulation: Regulation,
    network: Arc<RoadNetwork>,
}

/// `IntersectionEnv`'s `IDMVehicle` class constants.
pub fn idm_params() -> IdmParams {
    IdmParams { distance_wanted: 7.0, comfort_acc_max: 6.0, comfort_acc_min: -3.0, ..IdmParams::default() }
}

/// `rotation @ v` of a 2×2 matrix and a 2-vector (OpenBLAS dgemv: `fma(r0, x, r1 * y)`).
fn rotate(c: f64, s: f64, v: V2) -> V2 {
    [c.mul_add(v[0], -s * v[1]), s.mul_add(v[0], c * v[1])]
}

/// `IntersectionEnv._make_road()`'s network.
pub fn network() -> RoadNetwork {
    let lane_width = DEFAULT_WIDTH;
    let right_turn_radius = lane_width + 5.0;
    let left_turn_radius = right_turn_radius + lane_width;
    let outer_distance = right_turn_radius + lane_width / 2.0;
    let access_length = 50.0 + 50.0;
    let radians = |deg: f64| deg * (PI / 180.0);
    let (n, c, s) = (LineType::None, LineType::Continuous, LineType::Striped);
    let opts = |line_types: [LineType; 2], priority: i64| LaneOptions { line_types, priority, speed_limit: 10.0, ..LaneOptions::default() };
    let mut net = RoadNetwork::new();
    for corner in 0..4i64 {
        let angle = radians((90 * corner) as f64);
        let priority = if corner % 2 == 1 { 3 } else { 1 };
        let (cos, sin) = (angle.cos(), angle.sin());
        let rot = |v: V2| rotate(cos, sin, v);
        let prev = (corner - 1).rem_euclid(4);
        let next = (corner + 1).rem_euclid(4);
        let opposite = (corner + 2).rem_euclid(4);
        // Incoming
        let start = rot([lane_width / 2.0, access_length + outer_distance]);
        let end = rot([lane_width / 2.0, outer_distance]);
        net.add_lane(&format!("o{corner}"), &format!("ir{corner}"), Lane::straight(start, end, opts([s, c], priority)));
        // Right turn
        let r_center = rot([outer_distance, outer_distance]);
        net.add_lane(
            &format!("ir{corner}"),
            &format!("il{prev}"),
            Lane::circular(r_center, right_turn_radius, angle + radians(180.0), angle + radians(270.0), true, opts([n, c], priority)),
        );
        // Left turn
        let l_center = rot([-left_turn_radius + lane_width / 2.0, left_turn_radius - lane_width / 2.0]);
        net.add_lane(
            &format!("ir{corner}"),
            &format!("il{next}"),
            Lane::circular(l_center, left_turn_radius, angle + radians(0.0), angle + radians(-90.0), false, opts([n, n], priority - 1)),
        );
        // Straight
        let start = rot([lane_width / 2.0, outer_distance]);
        let end = rot([lane_width / 2.0, -outer_distance]);
        net.add_lane(&format!("ir{corner}"), &format!("il{opposite}"), Lane::straight(start, end, opts([s, n], priority)));
        // Exit
        let start = rot([access_length + outer_distance, lane_width / 2.0]);
        let end = rot([outer_distance, lane_width / 2.0]);
        net.add_lane(&format!("il{prev}"), &format!("o{prev}"), Lane::straight(end, start, opts([n, c], priority)));
    }
    net
}

impl Intersection {
    pub fn new(cfg: &Dict) -> Result<Self> {
        let pair = |key: &str| -> Result<[f64; 2]> {
            let bad = || HighwayError::config(key, format!("{key} must be [min, max]"));
            match cfg.get(key).and_then(|v| v.as_list()) {
                Some([a, b]) => Ok([a.as_f64().ok_or_else(bad)?, b.as_f64().ok_or_else(bad)?]),
                _ => Err(bad()),
            }
        };
        let destination = match cfg.get("destination") {
            None | Some(Value::None) => None,
            Some(Value::Str(s)) if s.is_empty() => None,
            Some(Value::Str(s)) => Some(s.clone()),
            Some(_) => return Err(HighwayError::config("destination", "destination must be None or a node name (e.g. \"o1\")")),
        };
        let frequency = int(cfg, "simulation_frequency", 1)?;
        let dt = 1.0 / frequency as f64;
        if period(dt) == 0 {
            return Err(HighwayError::config(
                "simulation_frequency",
                "intersection-v0 needs simulation_frequency >= 2 (highway-env's RegulatedRoad divides by zero below)",
            ));
        }
        let arrived_reward_is_int = matches!(cfg.get("arrived_reward"), Some(Value::Int(_)));
        let on_road_reward = match cfg.get("on_road_reward") {
            None => 0.0,
            Some(_) => num(cfg, "on_road_reward")?,
        };
        Ok(Self {
            duration: num(cfg, "duration")?,
            destination,
            controlled_vehicles: int(cfg, "controlled_vehicles", 1)? as usize,
            initial_vehicle_count: int(cfg, "initial_vehicle_count", 0)? as usize,
            spawn_probability: num(cfg, "spawn_probability")?,
            collision_reward: num(cfg, "collision_reward")?,
            high_speed_reward: num(cfg, "high_speed_reward")?,
            arrived_reward: num(cfg, "arrived_reward")?,
            arrived_reward_is_int,
            on_road_reward,
            reward_speed_range: pair("reward_speed_range")?,
            normalize_reward: boolean(cfg, "normalize_reward")?,
            offroad_terminal: boolean(cfg, "offroad_terminal")?,
            dt,
            frequency: frequency as usize,
            regulation: Regulation::default(),
            network: Arc::new(network()),
        })
    }

    pub fn empty_road(&self, connected_lanes: bool) -> Road {
        Road::new(self.network.clone(), connected_lanes)
    }

    /// `_make_road()` then `_make_vehicles(initial_vehicle_count)`.
    pub fn reset(&mut self, core: &mut Core) {
        core.road = self.empty_road(core.connected_lanes);
        core.controlled.clear();
        self.regulation = Regulation::new(0);
        let n = self.initial_vehicle_count;
        // Random vehicles: np.linspace(0, 80, n)[t] for t < n - 1
        let step = if n > 1 { 80.0 / (n - 1) as f64 } else { f64::NAN };
        for t in 0..n.saturating_sub(1) {
            self.spawn_vehicle(core, t as f64 * step + 0.0, 1.0, 1.0, 0.6, false);
        }
        for _ in 0..3 * self.frequency {
            core.road.act(&core.idm);
            self.before_road_step(core, self.dt);
            core.road.step(self.dt);
        }
        // Challenger vehicle
        self.spawn_vehicle(core, 60.0, 0.1, 0.0, 1.0, true);
        // Controlled vehicles
        let net = self.network.clone();
        for ego_id in 0..self.controlled_vehicles {
            let k = ego_id % 4;
            let Some(ego_lane) = net.index_by_name(&format!("o{k}"), &format!("ir{k}"), 0) else { continue };
            let destination = match &self.destination {
                Some(d) => d.clone(),
                None => format!("o{}", core.rng.integers(1, 4)),
            };
            let lane = net.lane(ego_lane);
            let long = 60.0 + 5.0 * core.rng.normal(1.0, 1.0);
            let mut ego = Vehicle::new_mdp(
                &net,
                lane.position(long, 0.0),
                lane.heading_at(60.0),
                lane.speed_limit,
                None,
                None,
                core.action.target_speeds.clone(),
                None,
            );
            match net.node(&destination) {
                Some(d) => ego.plan_route_to(&net, d),
                // shortest_path to an unknown node finds nothing: the route is the current lane
                None => ego.route = Some(vec![ego.lane_index.into()]),
            }
            if let Class::Mdp { speed_index, target_speeds } = &mut ego.class {
                *speed_index = speed_to_index(target_speeds, lane.speed_limit);
                ego.target_speed = target_speeds[*speed_index as usize];
            }
            let ego_pos = ego.position;
            core.controlled.push(core.road.vehicles.len());
            core.road.vehicles.push(ego);
            self.regulation.yielding.push(false);
            // Prevent early collisions
            let controlled = core.controlled.clone();
            self.retain(core, |i, v| {
                controlled.contains(&i) || norm(sub(v.position, ego_pos)).partial_cmp(&20.0) != Some(std::cmp::Ordering::Less)
            });
        }
    }

    /// Keeps the vehicles for which `keep(index, vehicle)` holds (with their yielding flags),
    /// re-indexing `core.controlled`.
    fn retain(&mut self, core: &mut Core, keep: impl Fn(usize, &Vehicle) -> bool) {
        self.regulation.yielding.resize(core.road.vehicles.len(), false);
        let old = std::mem::take(&mut core.road.vehicles);
        let flags = std::mem::take(&mut self.regulation.yielding);
        let mut remap = vec![usize::MAX; old.len()];
        for (i, (v, y)) in old.into_iter().zip(flags).enumerate() {
            if keep(i, &v) {
                remap[i] = core.road.vehicles.len();
                core.road.vehicles.push(v);
                self.regulation.yielding.push(y);
            }
        }
        core.controlled = core.controlled.iter().map(|&i| remap[i]).filter(|&i| i != usize::MAX).collect();
    }

    /// `_spawn_vehicle(longitudinal, position_deviation, speed_deviation, spawn_probability,
    /// go_straight)`.
    fn spawn_vehicle(
        &mut self,
        core: &mut Core,
        longitudinal: f64,
        position_deviation: f64,
        speed_deviation: f64,
        spawn_probability: f64,
        go_straight: bool,
    ) {
        if core.rng.uniform(0.0, 1.0) > spawn_probability {
            return;
        }
        let route = core.rng.choice_no_replace(4, 2);
        let from = route[0];
        let to = if go_straight { (from + 2) % 4 } else { route[1] };
        let net = self.network.clone();
        let Some(li) = net.index_by_name(&format!("o{from}"), &format!("ir{from}"), 0) else { return };
        let long = longitudinal + 5.0 + core.rng.normal(0.0, 1.0) * position_deviation;
        let speed = 8.0 + core.rng.normal(0.0, 1.0) * speed_deviation;
        let lane = net.lane(li);
        let mut v = Vehicle::new_idm(&net, &core.idm, lane.position(long, 0.0), lane.heading_at(long), speed, None, None, None, true, None);
        if core.road.vehicles.iter().any(|o| norm(sub(o.position, v.position)) < 15.0) {
            return;
        }
        match net.node(&format!("o{to}")) {
            Some(d) => v.plan_route_to(&net, d),
            None => v.route = Some(vec![v.lane_index.into()]),
        }
        let d = core.rng.uniform(core.idm.delta_range[0], core.idm.delta_range[1]);
        if let Class::Idm { delta, .. } = &mut v.class {
            *delta = d;
        }
        core.road.vehicles.push(v);
        self.regulation.yielding.push(false);
    }

    /// `RegulatedRoad.step(dt)` before `Road.step(dt)`.
    pub fn before_road_step(&mut self, core: &mut Core, dt: f64) {
        self.regulation.before_step(&mut core.road, dt);
    }

    /// `IntersectionEnv.step`'s tail: `_clear_vehicles()` then `_spawn_vehicle(spawn_probability)`.
    pub fn after_step(&mut self, core: &mut Core) {
        let net = self.network.clone();
        let controlled = core.controlled.clone();
        self.retain(core, |i, v| controlled.contains(&i) || !(is_leaving(&net, v) || v.route.is_none()));
        self.spawn_vehicle(core, 0.0, 1.0, 1.0, self.spawn_probability, false);
    }

    /// `_agent_rewards(action, vehicle)`: collision, high speed, arrived, on road.
    fn agent_rewards(&self, net: &RoadNetwork, v: &Vehicle) -> [f64; 4] {
        let scaled_speed = lmap(v.speed, self.reward_speed_range, [0.0, 1.0]);
        [
            if v.crashed { 1.0 } else { 0.0 },
            clip(scaled_speed, 0.0, 1.0),
            if has_arrived(net, v, 25.0) { 1.0 } else { 0.0 },
            if v.on_road(net) { 1.0 } else { 0.0 },
        ]
    }

    /// `_agent_reward(action, vehicle)`.
    fn agent_reward(&self, net: &RoadNetwork, v: &Vehicle) -> f64 {
        let r = self.agent_rewards(net, v);
        let weights = [self.collision_reward, self.high_speed_reward, self.arrived_reward, self.on_road_reward];
        let mut reward = 0.0;
        for (w, x) in weights.iter().zip(r.iter()) {
            reward += w * x;
        }
        if r[2] != 0.0 {
            reward = self.arrived_reward;
            // an int times a bool stays an int: no negative zero
            reward = if self.arrived_reward_is_int && r[3] == 0.0 { 0.0 } else { reward * r[3] };
        } else {
            reward *= r[3];
        }
        if self.normalize_reward {
            reward = lmap(reward, [self.collision_reward, self.arrived_reward], [0.0, 1.0]);
        }
        reward
    }

    /// `_rewards(action)`: the per-agent rewards averaged over the controlled vehicles.
    pub fn rewards(&self, core: &Core, _action: Option<i64>) -> Vec<(&'static str, f64)> {
        let net = &*core.road.network;
        let mut sums = [0.0; 4];
        for &i in &core.controlled {
            let r = self.agent_rewards(net, &core.road.vehicles[i]);
            for (s, x) in sums.iter_mut().zip(r) {
                *s += x;
            }
        }
        let n = core.controlled.len() as f64;
        let names = ["collision_reward", "high_speed_reward", "arrived_reward", "on_road_reward"];
        names.iter().zip(sums).map(|(&k, s)| (k, s / n)).collect()
    }

    /// `_reward(action)`: the mean of `_agent_reward` over the controlled vehicles.
    pub fn reward(&self, core: &Core, _rewards: &[(&'static str, f64)]) -> f64 {
        let net = &*core.road.network;
        let mut total = 0.0;
        for &i in &core.controlled {
            total += self.agent_reward(net, &core.road.vehicles[i]);
        }
        total / core.controlled.len() as f64
    }

    /// `_is_terminated()`.
    pub fn terminated(&self, core: &Core) -> bool {
        let net = &*core.road.network;
        let vs = || core.controlled.iter().map(|&i| &core.road.vehicles[i]);
        vs().any(|v| v.crashed)
            || vs().all(|v| has_arrived(net, v, 25.0))
            || (self.offroad_terminal && !core.ego().on_road(net))
    }

    /// `_is_truncated()`.
    pub fn truncated(&self, core: &Core) -> bool {
        core.time >= self.duration
    }

    /// `_info`'s `agents_rewards` and `agents_terminated` (tuples in highway-env, lists here).
    pub fn info_extra(&self, core: &Core) -> Vec<(&'static str, Value)> {
        let net = &*core.road.network;
        let vs = || core.controlled.iter().map(|&i| &core.road.vehicles[i]);
        vec![
            ("agents_rewards", Value::List(vs().map(|v| Value::Float(self.agent_reward(net, v))).collect())),
            (
                "agents_terminated",
                Value::List(vs().map(|v| Value::Bool(v.crashed || has_arrived(net, v, 25.0))).collect()),
            ),
        ]
    }

    /// The state's `regulation` key: `{"steps": RegulatedRoad.steps, "yielding": [indices into
    /// vehicles of the yielding ones]}`.
    pub fn export_state(&self) -> Vec<(&'static str, Value)> {
        let yielding = self.regulation.yielding.iter().enumerate().filter(|(_, y)| **y).map(|(i, _)| Value::Int(i as i64));
        vec![(
            "regulation",
            Value::Dict(dict([("steps", Value::Int(self.regulation.steps)), ("yielding", Value::List(yielding.collect()))])),
        )]
    }

    /// Loads the state's `regulation` key (see [`Intersection::export_state`]).
    pub fn import_state(&mut self, core: &Core, state: &Dict) -> Result<()> {
        let bad = || {
            HighwayError::invalid(
                "state.regulation",
                "state.regulation must be {\"steps\": int, \"yielding\": [indices into vehicles]} (intersection-v0's RegulatedRoad)",
            )
        };
        let r = state.get("regulation").and_then(|v| v.as_dict()).ok_or_else(bad)?;
        let steps = r.get("steps").and_then(|v| v.as_i64()).ok_or_else(bad)?;
        let n = core.road.vehicles.len();
        let mut yielding = vec![false; n];
        for i in r.get("yielding").and_then(|v| v.as_list()).ok_or_else(bad)? {
            match i.as_i64() {
                Some(i) if i >= 0 && (i as usize) < n => yielding[i as usize] = true,
                _ => return Err(bad()),
            }
        }
        self.regulation = Regulation { steps, yielding };
        Ok(())
    }
}

/// `"il" in lane_index[0] and "o" in lane_index[1]`: on an exit lane.
fn on_exit(net: &RoadNetwork, v: &Vehicle) -> bool {
    net.node_name(v.lane_index.from).contains("il") && net.node_name(v.lane_index.to).contains('o')
}

/// `has_arrived(vehicle, exit_distance)`.
pub fn has_arrived(net: &RoadNetwork, v: &Vehicle, exit_distance: f64) -> bool {
    on_exit(net, v) && net.lane(v.lane_index).local_coordinates(v.position).0 >= exit_distance
}

/// `_clear_vehicles`'s `is_leaving(vehicle)`.
fn is_leaving(net: &RoadNetwork, v: &Vehicle) -> bool {
    let lane = net.lane(v.lane_index);
    on_exit(net, v) && lane.local_coordinates(v.position).0 >= lane.length - 4.0 * LENGTH
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn network_layout() {
        let net = network();
        assert_eq!(net.lane_count(), 20);
        let names: Vec<&str> = net.from_nodes().iter().map(|&n| net.node_name(n)).collect();
        assert_eq!(names, ["o0", "ir0", "il3", "o1", "ir1", "il0", "o2", "ir2", "il1", "o3", "ir3", "il2"]);
        let l = net.lane(net.index_by_name("o0", "ir0", 0).unwrap_or_else(|| unreachable!()));
        assert_eq!((l.length, l.priority, l.speed_limit), (100.0, 1, 10.0));
        let left = net.lane(net.index_by_name("ir1", "il2", 0).unwrap_or_else(|| unreachable!()));
        assert_eq!(left.priority, 2);
        let (o0, o1) = (net.node("ir0").unwrap_or(0), net.node("o1").unwrap_or(0));
        let path: Vec<&str> = net.shortest_path(o0, o1).iter().map(|&n| net.node_name(n)).collect();
        assert_eq!(path, ["ir0", "il1", "o1"]);
    }
}
