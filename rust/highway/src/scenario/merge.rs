//! `merge-v0` (`MergeEnv`): a two-lane highway with an access ramp (straight, then sinusoidal,
//! then parallel to the highway) that ends at an `Obstacle`; the ego drives on the highway, one
//! IDM vehicle comes in on the ramp.

use crate::env::{abstract_default_config, Core};
use crate::error::{HighwayError, Result};
use crate::geom::lmap;
use crate::lane::{Lane, LaneOptions, LineType, DEFAULT_WIDTH};
use crate::network::{LaneIndex, RoadNetwork};
use crate::road::Road;
use crate::value::{Dict, Value};
use crate::vehicle::{ObjectKind, RoadObject, Vehicle};
use std::f64::consts::PI;
use std::sync::Arc;

/// The config keys `MergeEnv` adds.
pub const KEYS: [&str; 6] = [
    "collision_reward",
    "right_lane_reward",
    "high_speed_reward",
    "reward_speed_range",
    "merging_speed_reward",
    "lane_change_reward",
];

/// The road's section lengths: before, converging, merge, after.
const ENDS: [f64; 4] = [150.0, 80.0, 80.0, 150.0];

/// `MergeEnv.default_config()`.
pub fn default_config() -> Dict {
    let mut c = abstract_default_config();
    c.set("collision_reward", Value::Int(-1));
    c.set("right_lane_reward", Value::f(0.1));
    c.set("high_speed_reward", Value::f(0.2));
    c.set("reward_speed_range", Value::List(vec![Value::Int(20), Value::Int(30)]));
    c.set("merging_speed_reward", Value::f(-0.5));
    c.set("lane_change_reward", Value::f(-0.05));
    c
}

/// A number of the config (`int`, `float` or `bool`, as Python's arithmetic takes it).
fn weight(cfg: &Dict, key: &str) -> Result<f64> {
    match cfg.get(key) {
        Some(Value::Bool(b)) => Ok(if *b { 1.0 } else { 0.0 }),
        Some(v) => v.as_f64().ok_or_else(|| HighwayError::config(key, format!("{key} must be a number"))),
        None => Ok(0.0),
    }
}

/// `MergeEnv`'s parameters and road network.
#[derive(Clone, Debug)]
pub struct Merge {
    pub collision_reward: f64,
    pub right_lane_reward: f64,
    pub high_speed_reward: f64,
    pub merging_speed_reward: f64,
    pub lane_change_reward: f64,
    pub reward_speed_range: [f64; 2],
    network: Arc<RoadNetwork>,
    /// `("b", "c", 2)`: the merging lane alongside the highway.
    merge_lane: LaneIndex,
    /// The `Obstacle` at the end of the merging lane, as built.
    obstacle: RoadObject,
}

/// `MergeEnv._make_road()`'s network (and the obstacle's position, `lbc.position(ends[2], 0)`).
pub fn network() -> (RoadNetwork, [f64; 2]) {
    use LineType::{ContinuousLine as C, None as N, Striped as S};
    let opts = |line_types: [LineType; 2], forbidden: bool| LaneOptions { line_types, forbidden, ..LaneOptions::default() };
    let mut net = RoadNetwork::new();
    let [before, converging, merge, after] = ENDS;
    let (x_b, x_c, x_d) = (before + converging, before + converging + merge, before + converging + merge + after);
    let y = [0.0, DEFAULT_WIDTH];
    let line_type = [[C, S], [N, C]];
    let line_type_merge = [[C, S], [N, S]];
    for i in 0..2 {
        net.add_lane("a", "b", Lane::straight([0.0, y[i]], [x_b, y[i]], opts(line_type[i], false)));
        net.add_lane("b", "c", Lane::straight([x_b, y[i]], [x_c, y[i]], opts(line_type_merge[i], false)));
        net.add_lane("c", "d", Lane::straight([x_c, y[i]], [x_d, y[i]], opts(line_type[i], false)));
    }
    let amplitude = 3.25;
    let y_ramp = 6.5 + 4.0 + 4.0;
    let ljk = Lane::straight([0.0, y_ramp], [before, y_ramp], opts([C, C], true));
    let lkb = Lane::sine(
        ljk.position(before, -amplitude),
        ljk.position(x_b, -amplitude),
        amplitude,
        2.0 * PI / (2.0 * converging),
        PI / 2.0,
        opts([C, C], true),
    );
    let start = lkb.position(converging, 0.0);
    let lbc = Lane::straight(start, [start[0] + merge, start[1] + 0.0], opts([N, C], true));
    let obstacle = lbc.position(merge, 0.0);
    net.add_lane("j", "k", ljk);
    net.add_lane("k", "b", lkb);
    net.add_lane("b", "c", lbc);
    (net, obstacle)
}

impl Merge {
    pub fn new(cfg: &Dict) -> Result<Self> {
        let reward_speed_range = match cfg.get("reward_speed_range").and_then(|v| v.as_list()) {
            Some([a, b]) => match (a.as_f64(), b.as_f64()) {
                (Some(a), Some(b)) => [a, b],
                _ => return Err(HighwayError::config("reward_speed_range", "reward_speed_range must be [min, max]")),
            },
            _ => return Err(HighwayError::config("reward_speed_range", "reward_speed_range must be [min, max]")),
        };
        let (net, obstacle_pos) = network();
        let merge_lane = net
            .index_by_name("b", "c", 2)
            .ok_or_else(|| HighwayError::invalid("env_id", "merge network lacks lane (b, c, 2)"))?;
        let obstacle = RoadObject::new(&net, ObjectKind::Obstacle, obstacle_pos, 0.0, 0.0);
        Ok(Self {
            collision_reward: weight(cfg, "collision_reward")?,
            right_lane_reward: weight(cfg, "right_lane_reward")?,
            high_speed_reward: weight(cfg, "high_speed_reward")?,
            merging_speed_reward: weight(cfg, "merging_speed_reward")?,
            lane_change_reward: weight(cfg, "lane_change_reward")?,
            reward_speed_range,
            network: Arc::new(net),
            merge_lane,
            obstacle,
        })
    }

    /// The road with no vehicles and no objects.
    pub fn empty_road(&self, connected_lanes: bool) -> Road {
        Road::new(self.network.clone(), connected_lanes)
    }

    /// `_make_road()` then `_make_vehicles()`.
    pub fn reset(&mut self, core: &mut Core) {
        core.road = self.empty_road(core.connected_lanes);
        core.road.objects.push(self.obstacle.clone());
        core.controlled.clear();
        let net = self.network.clone();
        let lane = |from: &str, to: &str, id: usize| net.index_by_name(from, to, id).map(|li| net.lane(li));
        let (Some(ab0), Some(ab1), Some(jk)) = (lane("a", "b", 0), lane("a", "b", 1), lane("j", "k", 0)) else {
            return;
        };
        let ego = Vehicle::new_mdp(&net, ab1.position(30.0, 0.0), 0.0, 30.0, None, None, core.action.target_speeds.clone(), None);
        core.controlled.push(0);
        core.road.vehicles.push(ego);
        for (x, speed) in [(90.0, 29.0), (70.0, 31.0), (5.0, 31.5)] {
            let l = if core.rng.integers(0, 2) == 0 { ab0 } else { ab1 };
            let position = l.position(x + core.rng.uniform(-5.0, 5.0), 0.0);
            let speed = speed + core.rng.uniform(-1.0, 1.0);
            let v = Vehicle::new_idm(&net, &core.idm, position, 0.0, speed, None, None, None, true, None);
            core.road.vehicles.push(v);
        }
        let mut merging = Vehicle::new_idm(&net, &core.idm, jk.position(110.0, 0.0), 0.0, 20.0, None, None, None, true, None);
        merging.target_speed = 30.0;
        core.road.vehicles.push(merging);
    }

    /// `MergeEnv._rewards(action)`; `action` `None` (reset) is not a lane change.
    pub fn rewards(&self, core: &Core, action: Option<i64>) -> Vec<(&'static str, f64)> {
        let ego = core.ego();
        let scaled_speed = lmap(ego.speed, self.reward_speed_range, [0.0, 1.0]);
        let mut merging = 0.0;
        for v in &core.road.vehicles {
            if v.lane_index == self.merge_lane {
                merging += (v.target_speed - v.speed) / v.target_speed;
            }
        }
        vec![
            ("collision_reward", if ego.crashed { 1.0 } else { 0.0 }),
            ("right_lane_reward", ego.lane_index.id as f64 / 1.0),
            ("high_speed_reward", scaled_speed),
            ("lane_change_reward", if matches!(action, Some(0 | 2)) { 1.0 } else { 0.0 }),
            ("merging_speed_reward", merging),
        ]
    }

    /// `MergeEnv._reward(action)`: the weighted sum mapped from `[collision + merging_speed,
    /// high_speed + right_lane]` to `[0, 1]`.
    pub fn reward(&self, _core: &Core, rewards: &[(&'static str, f64)]) -> f64 {
        let (reward, _) = super::weighted_sum(rewards, |name| match name {
            "collision_reward" => self.collision_reward,
            "right_lane_reward" => self.right_lane_reward,
            "high_speed_reward" => self.high_speed_reward,
            "lane_change_reward" => self.lane_change_reward,
            "merging_speed_reward" => self.merging_speed_reward,
            _ => 0.0,
        });
        lmap(
            reward,
            [self.collision_reward + self.merging_speed_reward, self.high_speed_reward + self.right_lane_reward],
            [0.0, 1.0],
        )
    }

    /// `MergeEnv._is_terminated()`: crashed, or past the ramp (`x > 370`).
    pub fn terminated(&self, core: &Core) -> bool {
        let ego = core.ego();
        ego.crashed || ego.position[0] > 370.0
    }

    /// `MergeEnv._is_truncated()`: never (merge-v0 has no time limit).
    pub fn truncated(&self, _core: &Core) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_geometry() {
        let (net, obstacle) = network();
        assert_eq!(net.lane_count(), 9);
        assert_eq!(net.road_len(net.node("b").unwrap_or(0), net.node("c").unwrap_or(0)), 3);
        let kb = net.index_by_name("k", "b", 0).map(|l| net.lane(l).clone()).unwrap_or_else(|| unreachable!());
        // the sine lane starts at the ramp's offset and ends 2 amplitudes closer to the highway
        assert_eq!(kb.position(0.0, 0.0), [150.0, 14.5]);
        let end = kb.position(80.0, 0.0);
        assert!((end[0] - 230.0).abs() < 1e-12 && (end[1] - 8.0).abs() < 1e-12, "{end:?}");
        assert!(kb.heading_at(0.0).abs() < 1e-15 && kb.heading_at(40.0) < -0.1);
        let (s, r) = kb.local_coordinates(kb.position(33.0, 0.7));
        assert!((s - 33.0).abs() < 1e-12 && (r - 0.7).abs() < 1e-12);
        assert!((obstacle[0] - 310.0).abs() < 1e-12 && (obstacle[1] - 8.0).abs() < 1e-12);
        // the obstacle sits on the merging lane; the ramp is forbidden to lane changes
        let bc2 = net.index_by_name("b", "c", 2).unwrap_or_else(|| unreachable!());
        assert_eq!(net.closest_lane_index(obstacle, 0.0), bc2);
        assert!(!net.lane(bc2).is_reachable_from([300.0, 4.0]));
        // the end of the ramp leads onto the merging lane, the end of a->b lane 1 onto b->c lane 1
        let kb_i = net.index_by_name("k", "b", 0).unwrap_or_else(|| unreachable!());
        assert_eq!(net.next_lane(kb_i, None, [229.0, 8.0]), bc2);
        let ab1 = net.index_by_name("a", "b", 1).unwrap_or_else(|| unreachable!());
        assert_eq!(net.next_lane(ab1, None, [229.0, 4.0]), net.index_by_name("b", "c", 1).unwrap_or_else(|| unreachable!()));
    }

    #[test]
    fn default_weights_and_reward_bounds() {
        let m = Merge::new(&default_config()).unwrap_or_else(|e| unreachable!("{e}"));
        assert_eq!(m.collision_reward + m.merging_speed_reward, -1.5);
        assert_eq!(m.reward_speed_range, [20.0, 30.0]);
    }
}
