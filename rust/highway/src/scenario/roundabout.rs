//! `roundabout-v0` (`RoundaboutEnv`): a two-lane ring with four sine-shaped entries and exits,
//! the ego entering from the south towards the north exit, and four IDM vehicles with planned
//! routes to random exits.

use crate::env::{abstract_default_config, boolean, num, Core};
use crate::error::{HighwayError, Result};
use crate::geom::lmap;
use crate::lane::{Lane, LaneOptions, LineType};
use crate::network::{LaneIndex, NodeId, RoadNetwork};
use crate::road::Road;
use crate::value::{dict, Dict, Value};
use crate::vehicle::{speed_to_index, Class, Vehicle};
use std::f64::consts::PI;
use std::sync::Arc;

/// The config keys `RoundaboutEnv` adds (plus `on_road_reward`, read by `_reward` through
/// `config.get`).
pub const KEYS: [&str; 10] = [
    "observation",
    "action",
    "incoming_vehicle_destination",
    "collision_reward",
    "high_speed_reward",
    "right_lane_reward",
    "lane_change_reward",
    "duration",
    "normalize_reward",
    "on_road_reward",
];

/// The destinations of the other vehicles (`destinations` in `_make_vehicles`).
const DESTINATIONS: [&str; 3] = ["exr", "sxr", "nxr"];

/// `RoundaboutEnv.default_config()`.
pub fn default_config() -> Dict {
    let mut c = abstract_default_config();
    let ints = |xs: [i64; 2]| Value::List(xs.iter().map(|&x| Value::Int(x)).collect());
    let features_range = dict([
        ("x", ints([-100, 100])),
        ("y", ints([-100, 100])),
        ("vx", ints([-15, 15])),
        ("vy", ints([-15, 15])),
    ]);
    let mut set = |k: &str, v: Value| c.set(k, v);
    set(
        "observation",
        Value::Dict(dict([
            ("type", Value::s("Kinematics")),
            ("absolute", Value::Bool(true)),
            ("features_range", Value::Dict(features_range)),
        ])),
    );
    set(
        "action",
        Value::Dict(dict([
            ("type", Value::s("DiscreteMetaAction")),
            ("target_speeds", Value::List(vec![Value::Int(0), Value::Int(8), Value::Int(16)])),
        ])),
    );
    set("incoming_vehicle_destination", Value::None);
    set("collision_reward", Value::Int(-1));
    set("high_speed_reward", Value::f(0.2));
    set("right_lane_reward", Value::Int(0));
    set("lane_change_reward", Value::f(-0.05));
    set("screen_width", Value::Int(600));
    set("screen_height", Value::Int(600));
    set("centering_position", Value::List(vec![Value::f(0.5), Value::f(0.6)]));
    set("duration", Value::Int(11));
    set("normalize_reward", Value::Bool(true));
    c
}

/// `np.deg2rad(x)` = `x * (pi / 180)`.
#[inline]
fn deg2rad(x: f64) -> f64 {
    x * (PI / 180.0)
}

/// The network of `RoundaboutEnv._make_road()`, lanes added in highway-env's order.
pub fn network() -> RoadNetwork {
    let center = [0.0, 0.0];
    let radius = 20.0;
    let alpha = 24.0;
    let mut net = RoadNetwork::new();
    let radii = [radius, radius + 4.0];
    let (n, c, s) = (LineType::None, LineType::Continuous, LineType::Striped);
    let line = [[c, s], [n, c]];
    // (from, to, start phase [deg], end phase [deg]) of the ring's eight arcs
    let arcs: [(&str, &str, f64, f64); 8] = [
        ("se", "ex", 90.0 - alpha, alpha),
        ("ex", "ee", alpha, -alpha),
        ("ee", "nx", -alpha, -90.0 + alpha),
        ("nx", "ne", -90.0 + alpha, -90.0 - alpha),
        ("ne", "wx", -90.0 - alpha, -180.0 + alpha),
        ("wx", "we", -180.0 + alpha, -180.0 - alpha),
        ("we", "sx", 180.0 - alpha, 90.0 + alpha),
        ("sx", "se", 90.0 + alpha, 90.0 - alpha),
    ];
    for lane in 0..2 {
        for &(from, to, start, end) in &arcs {
            let o = LaneOptions { line_types: line[lane], ..LaneOptions::default() };
            net.add_lane(from, to, Lane::circular(center, radii[lane], deg2rad(start), deg2rad(end), false, o));
        }
    }

    // Access lanes: (r)oad/(s)ine
    let access = 170.0;
    let dev = 85.0;
    let a = 5.0;
    let delta_st = 0.2 * dev;
    let delta_en = dev - delta_st;
    let w = 2.0 * PI / dev;
    let opts = |l: [LineType; 2]| LaneOptions { line_types: l, ..LaneOptions::default() };
    let sine_in = -PI / 2.0;
    let sine_out = -PI / 2.0 + w * delta_en;

    net.add_lane("ser", "ses", Lane::straight([2.0, access], [2.0, dev / 2.0], opts([s, c])));
    net.add_lane("ses", "se", Lane::sine([2.0 + a, dev / 2.0], [2.0 + a, dev / 2.0 - delta_st], a, w, sine_in, opts([c, c])));
    net.add_lane("sx", "sxs", Lane::sine([-2.0 - a, -dev / 2.0 + delta_en], [-2.0 - a, dev / 2.0], a, w, sine_out, opts([c, c])));
    net.add_lane("sxs", "sxr", Lane::straight([-2.0, dev / 2.0], [-2.0, access], opts([n, c])));

    net.add_lane("eer", "ees", Lane::straight([access, -2.0], [dev / 2.0, -2.0], opts([s, c])));
    net.add_lane("ees", "ee", Lane::sine([dev / 2.0, -2.0 - a], [dev / 2.0 - delta_st, -2.0 - a], a, w, sine_in, opts([c, c])));
    net.add_lane("ex", "exs", Lane::sine([-dev / 2.0 + delta_en, 2.0 + a], [dev / 2.0, 2.0 + a], a, w, sine_out, opts([c, c])));
    net.add_lane("exs", "exr", Lane::straight([dev / 2.0, 2.0], [access, 2.0], opts([n, c])));

    net.add_lane("ner", "nes", Lane::straight([-2.0, -access], [-2.0, -dev / 2.0], opts([s, c])));
    net.add_lane("nes", "ne", Lane::sine([-2.0 - a, -dev / 2.0], [-2.0 - a, -dev / 2.0 + delta_st], a, w, sine_in, opts([c, c])));
    net.add_lane("nx", "nxs", Lane::sine([2.0 + a, dev / 2.0 - delta_en], [2.0 + a, -dev / 2.0], a, w, sine_out, opts([c, c])));
    net.add_lane("nxs", "nxr", Lane::straight([2.0, -dev / 2.0], [2.0, -access], opts([n, c])));

    net.add_lane("wer", "wes", Lane::straight([-access, 2.0], [-dev / 2.0, 2.0], opts([s, c])));
    net.add_lane("wes", "we", Lane::sine([-dev / 2.0, 2.0 + a], [-dev / 2.0 + delta_st, 2.0 + a], a, w, sine_in, opts([c, c])));
    net.add_lane("wx", "wxs", Lane::sine([dev / 2.0 - delta_en, -2.0 - a], [-dev / 2.0, -2.0 - a], a, w, sine_out, opts([c, c])));
    net.add_lane("wxs", "wxr", Lane::straight([-dev / 2.0, -2.0], [-access, -2.0], opts([n, c])));
    net
}

/// `RoundaboutEnv`'s parameters.
#[derive(Clone, Debug)]
pub struct Roundabout {
    /// `incoming_vehicle_destination` (an index into the destinations, Python's negative
    /// indices allowed; `None`: drawn).
    pub incoming_vehicle_destination: Option<usize>,
    pub duration: f64,
    pub collision_reward: f64,
    pub high_speed_reward: f64,
    pub lane_change_reward: f64,
    pub on_road_reward: f64,
    pub normalize_reward: bool,
    network: Arc<RoadNetwork>,
}

fn node(net: &RoadNetwork, name: &str) -> NodeId {
    // every name used here is a node of `network()`
    net.node(name).unwrap_or_default()
}

fn lane_index(net: &RoadNetwork, from: &str, to: &str, id: usize) -> LaneIndex {
    net.index_by_name(from, to, id).unwrap_or_else(|| net.index_flat(0))
}

impl Roundabout {
    pub fn new(cfg: &Dict) -> Result<Self> {
        let incoming_vehicle_destination = match cfg.get("incoming_vehicle_destination") {
            None | Some(Value::None) => None,
            Some(Value::Int(i)) if (-3..3).contains(i) => Some(i.rem_euclid(3) as usize),
            Some(_) => {
                return Err(HighwayError::config(
                    "incoming_vehicle_destination",
                    "incoming_vehicle_destination must be None or an int index into [\"exr\", \"sxr\", \"nxr\"] (-3 to 2)",
                ))
            }
        };
        let collision_reward = num(cfg, "collision_reward")?;
        let high_speed_reward = num(cfg, "high_speed_reward")?;
        let normalize_reward = boolean(cfg, "normalize_reward")?;
        if normalize_reward && collision_reward == high_speed_reward {
            return Err(HighwayError::config(
                "high_speed_reward",
                "normalize_reward needs collision_reward != high_speed_reward (highway-env divides by their difference)",
            ));
        }
        let on_road_reward = match cfg.get("on_road_reward") {
            None => 0.0,
            Some(_) => num(cfg, "on_road_reward")?,
        };
        Ok(Self {
            incoming_vehicle_destination,
            duration: num(cfg, "duration")?,
            collision_reward,
            high_speed_reward,
            lane_change_reward: num(cfg, "lane_change_reward")?,
            on_road_reward,
            normalize_reward,
            network: Arc::new(network()),
        })
    }

    pub fn empty_road(&self, connected_lanes: bool) -> Road {
        Road::new(self.network.clone(), connected_lanes)
    }

    /// `_make_road()` then `_make_vehicles()`.
    pub fn reset(&mut self, core: &mut Core) {
        core.road = self.empty_road(core.connected_lanes);
        core.controlled.clear();
        let net = self.network.clone();
        let position_deviation = 2.0;
        let speed_deviation = 2.0;

        // Ego-vehicle
        let ego_lane = net.lane(lane_index(&net, "ser", "ses", 0));
        let pos = ego_lane.position(125.0, 0.0);
        let heading = ego_lane.heading_at(140.0);
        let mut ego = Vehicle::new_mdp(&net, pos, heading, 8.0, None, None, core.action.target_speeds.clone(), None);
        ego.plan_route_to(&net, node(&net, "nxs"));
        core.controlled.push(core.road.vehicles.len());
        core.road.vehicles.push(ego);

        let destinations: Vec<NodeId> = DESTINATIONS.iter().map(|d| node(&net, d)).collect();
        let idm = core.idm.clone();
        let make = |core: &mut Core, lane: LaneIndex, longitudinal: f64, speed: f64, destination: Option<usize>| {
            let l = net.lane(lane);
            let mut v = Vehicle::new_idm(
                &net,
                &idm,
                l.position(longitudinal, 0.0),
                l.heading_at(longitudinal),
                speed,
                None,
                None,
                None,
                true,
                None,
            );
            let dest = match destination {
                Some(d) => d,
                None => core.rng.choice_index(destinations.len()),
            };
            v.plan_route_to(&net, destinations[dest]);
            // randomize_behavior()
            let d = core.rng.uniform(idm.delta_range[0], idm.delta_range[1]);
            if let Class::Idm { delta, .. } = &mut v.class {
                *delta = d;
            }
            core.road.vehicles.push(v);
        };

        // Incoming vehicle
        let longitudinal = 5.0 + core.rng.normal(0.0, 1.0) * position_deviation;
        let speed = 16.0 + core.rng.normal(0.0, 1.0) * speed_deviation;
        make(core, lane_index(&net, "we", "sx", 1), longitudinal, speed, self.incoming_vehicle_destination);

        // Other vehicles
        for i in [1.0, -1.0] {
            let longitudinal = 20.0 * i + core.rng.normal(0.0, 1.0) * position_deviation;
            let speed = 16.0 + core.rng.normal(0.0, 1.0) * speed_deviation;
            make(core, lane_index(&net, "we", "sx", 0), longitudinal, speed, None);
        }

        // Entering vehicle
        let longitudinal = 50.0 + core.rng.normal(0.0, 1.0) * position_deviation;
        let speed = 16.0 + core.rng.normal(0.0, 1.0) * speed_deviation;
        make(core, lane_index(&net, "eer", "ees", 0), longitudinal, speed, None);
    }

    /// `RoundaboutEnv._rewards(action)`. On reset (`action` None) highway-env passes a sample of
    /// the action space, drawn from the space's own generator; the twin counts no lane change.
    pub fn rewards(&self, core: &Core, action: Option<i64>) -> Vec<(&'static str, f64)> {
        let ego = core.ego();
        // MDPVehicle.get_speed_index: the ego's speed_index, else the default speeds' index
        let speed_index = match &ego.class {
            Class::Mdp { speed_index, .. } => *speed_index,
            Class::Idm { .. } => speed_to_index(&crate::env::default_target_speeds(), ego.speed),
        };
        let n_default = crate::env::default_target_speeds().len() as f64;
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        vec![
            ("collision_reward", b(ego.crashed)),
            ("high_speed_reward", speed_index as f64 / (n_default - 1.0)),
            ("lane_change_reward", b(matches!(action, Some(0) | Some(2)))),
            ("on_road_reward", b(ego.on_road(&core.road.network))),
        ]
    }

    /// `RoundaboutEnv._reward(action)`.
    pub fn reward(&self, _core: &Core, rewards: &[(&'static str, f64)]) -> f64 {
        let (mut reward, on_road) = super::weighted_sum(rewards, |name| match name {
            "collision_reward" => self.collision_reward,
            "high_speed_reward" => self.high_speed_reward,
            "lane_change_reward" => self.lane_change_reward,
            "on_road_reward" => self.on_road_reward,
            _ => 0.0,
        });
        if self.normalize_reward {
            reward = lmap(reward, [self.collision_reward, self.high_speed_reward], [0.0, 1.0]);
        }
        reward * on_road
    }

    /// `RoundaboutEnv._is_terminated()`.
    pub fn terminated(&self, core: &Core) -> bool {
        core.ego().crashed
    }

    /// `RoundaboutEnv._is_truncated()`.
    pub fn truncated(&self, core: &Core) -> bool {
        core.time >= self.duration
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::V2;

    #[test]
    fn network_layout() {
        let net = network();
        // 8 arcs x 2 lanes + 16 access lanes
        assert_eq!(net.lane_count(), 32);
        let se = net.index_by_name("se", "ex", 1).unwrap_or_else(|| unreachable!());
        let l = net.lane(se);
        // counter-clockwise arc from 66 deg to 24 deg on radius 24: positive length
        assert!((l.length - 24.0 * deg2rad(42.0)).abs() < 1e-12, "{}", l.length);
        // the south entry ends where its sine lane starts
        let ser = net.lane(net.index_by_name("ser", "ses", 0).unwrap_or_else(|| unreachable!()));
        assert_eq!(ser.position(ser.length, 0.0), [2.0, 42.5]);
        let path = net.shortest_path(node(&net, "ses"), node(&net, "nxs"));
        let names: Vec<&str> = path.iter().map(|&n| net.node_name(n)).collect();
        assert_eq!(names, ["ses", "se", "ex", "ee", "nx", "nxs"]);
        assert_eq!(deg2rad(66.0).to_bits(), 0x3ff26e40d7653223);
    }

    /// Circular and sine lanes of the roundabout against highway-env 1.12.2's values (numpy with
    /// its AVX-512 kernels off, i.e. libm): length, `position(s, r)`, `heading_at(s)` and
    /// `local_coordinates(p)`, bit for bit.
    #[test]
    fn circular_and_sine_lanes_match_highway_env() {
        let net = network();
        #[allow(clippy::type_complexity)]
        let cases: [((&str, &str, usize), f64, f64, V2, [u64; 6]); 4] = [
            (
                ("we", "sx", 1),
                5.0,
                0.0,
                [-19.3, 14.2],
                [
                    0x403197c987c952c2,
                    0xc0336e9798373d8b,
                    0x402c2bb43bbfa1fe,
                    0x3fee31d7041fb998,
                    0x4014aea9a6107d38,
                    0xbfa3f67f7531d200,
                ],
            ),
            (
                ("wx", "we", 0),
                3.0,
                -1.5,
                [-20.1, -0.7],
                [
                    0x4030c152382d7367,
                    0xc031d5d508a82c8e,
                    0xc013a87d9d8f1ba3,
                    0xc011c6277994fcae,
                    0x401eb9b2575a0a46,
                    0x3fbcb82e09185600,
                ],
            ),
            (
                ("ses", "se", 0),
                3.0,
                0.5,
                [6.1, 40.0],
                [
                    0x4031000000000000,
                    0x4004fac1e81ab270,
                    0x4043c00000000000,
                    0xbff7d5bd8878f2fb,
                    0x4004000000000000,
                    0x40100f38e6b633be,
                ],
            ),
            (
                ("nx", "nxs", 0),
                10.0,
                0.0,
                [7.3, -30.0],
                [
                    0x4031000000000000,
                    0x40053c8778fc1b34,
                    0xc041c00000000000,
                    0xbffc06a6842f5499,
                    0x4012000000000000,
                    0x400a8160f0f1d48d,
                ],
            ),
        ];
        for ((from, to, id), s, r, p, bits) in cases {
            let l = net.lane(lane_index(&net, from, to, id));
            let pos = l.position(s, r);
            let (ls, lr) = l.local_coordinates(p);
            let got = [l.length, pos[0], pos[1], l.heading_at(s), ls, lr].map(f64::to_bits);
            assert_eq!(got, bits, "{from}->{to}[{id}]");
        }
    }

    #[test]
    fn config_checks() {
        let mut cfg = default_config();
        assert!(Roundabout::new(&cfg).is_ok());
        cfg.set("incoming_vehicle_destination", Value::Int(-1));
        assert_eq!(Roundabout::new(&cfg).map(|r| r.incoming_vehicle_destination).ok(), Some(Some(2)));
        cfg.set("incoming_vehicle_destination", Value::Int(3));
        assert!(Roundabout::new(&cfg).is_err());
        let mut cfg = default_config();
        cfg.set("high_speed_reward", Value::Int(-1));
        assert!(Roundabout::new(&cfg).is_err());
    }
}
