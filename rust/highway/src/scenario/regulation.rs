//! `highway_env.road.regulation.RegulatedRoad`: every `1 / dt / REGULATION_FREQUENCY` frames,
//! before the vehicles move, pairs of vehicles whose constant-speed predictions along their
//! routes come close yield by lane priority (or the one behind yields); a yielding
//! `IDMVehicle` gets target speed 0 until the next regulation frame
//! (`YIELD_DURATION = 0`), when it gets its lane's speed limit back.
//!
//! The per-vehicle `is_yielding` flags live here, parallel to `road.vehicles`: the scenario
//! that owns a [`Regulation`] keeps them aligned whenever it adds or removes vehicles.
//!
//! Float order follows highway-env on this machine's OpenBLAS: `rotation @ corners.T` (dgemm)
//! is `fma(r01, y, r00 * x)`, `rotation.dot(v)` of a 2×2 matrix and a 2-vector (dgemv) is
//! `fma(r00, x, r01 * y)`, `np.dot` of 2-vectors is `a0 * b0 + a1 * b1` (OpenBLAS's Haswell ddot, see `geom`).

use crate::geom::{dot, norm, sub, V2};
use crate::network::{LaneIndex, RoadNetwork, RouteEntry};
use crate::road::Road;
use crate::vehicle::{Vehicle, LENGTH, WIDTH};

/// `RegulatedRoad.REGULATION_FREQUENCY`.
pub const REGULATION_FREQUENCY: i64 = 2;
/// `RegulatedRoad.YIELD_DURATION` (so a vehicle yields for one regulation period).
pub const YIELD_DURATION: f64 = 0.0;
/// The prediction times of `is_conflict_possible`: `np.arange(0.25, 3, 0.25)`.
const HORIZON_STEPS: usize = 11;

/// A vehicle's constant-speed prediction: `(position, heading)` at each time.
type Prediction = [(V2, f64); HORIZON_STEPS];

/// The regulation's state: `RegulatedRoad.steps` and the vehicles' `is_yielding` flags.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Regulation {
    /// `RegulatedRoad.steps`: frames stepped since the road was made (warm-up included).
    pub steps: i64,
    /// `getattr(v, "is_yielding", False)` per vehicle of `road.vehicles` (`yield_timer` is
    /// always 0 while yielding, as `YIELD_DURATION` is 0).
    pub yielding: Vec<bool>,
}

/// `int(1 / dt / REGULATION_FREQUENCY)`: the regulation period in frames (0 when
/// `simulation_frequency` is below 2, where highway-env divides by zero).
pub fn period(dt: f64) -> i64 {
    (1.0 / dt / REGULATION_FREQUENCY as f64) as i64
}

impl Regulation {
    /// A fresh regulation for a road with `n` vehicles.
    pub fn new(n: usize) -> Self {
        Self { steps: 0, yielding: vec![false; n] }
    }

    /// Whether `road.vehicles[i]` is yielding.
    pub fn is_yielding(&self, i: usize) -> bool {
        self.yielding.get(i).copied().unwrap_or(false)
    }

    /// `RegulatedRoad.step(dt)` up to (not including) `Road.step(dt)`: counts the frame and
    /// enforces the road rules on regulation frames.
    pub fn before_step(&mut self, road: &mut Road, dt: f64) {
        self.yielding.resize(road.vehicles.len(), false);
        self.steps += 1;
        let p = period(dt);
        if p != 0 && self.steps % p == 0 {
            self.enforce_road_rules(road);
        }
    }

    /// `RegulatedRoad.enforce_road_rules()`.
    pub fn enforce_road_rules(&mut self, road: &mut Road) {
        let net = &*road.network;
        self.yielding.resize(road.vehicles.len(), false);
        // Unfreeze the previous yielding vehicles (yield_timer 0 >= YIELD_DURATION * frequency).
        for (v, y) in road.vehicles.iter_mut().zip(self.yielding.iter_mut()) {
            if *y {
                v.target_speed = net.lane(v.lane_index).speed_limit;
                *y = false;
            }
        }
        // The predictions do not depend on target speeds, so one per vehicle serves every pair.
        let preds: Vec<Prediction> = road.vehicles.iter().map(|v| predict_trajectory_constant_speed(net, v)).collect();
        let n = road.vehicles.len();
        for i in 0..n.saturating_sub(1) {
            for j in i + 1..n {
                if is_conflict_possible(&preds[i], &preds[j]) {
                    let k = respect_priorities(net, &road.vehicles, i, j);
                    // Only a ControlledVehicle that is not an MDPVehicle yields: the IDM ones.
                    if road.vehicles[k].is_idm() {
                        road.vehicles[k].target_speed = 0.0;
                        self.yielding[k] = true;
                    }
                }
            }
        }
    }
}

/// `RoadNetwork.position_heading_along_route(route, longitudinal, lateral, current_lane_index)`.
pub fn position_heading_along_route(
    net: &RoadNetwork,
    route: &[RouteEntry],
    longitudinal: f64,
    lateral: f64,
    current: LaneIndex,
) -> (V2, f64) {
    let head = |e: &RouteEntry| -> LaneIndex {
        let id = match e.id {
            Some(i) => i as usize,
            None => {
                if (current.id as usize) < net.road_len(current.from, current.to) {
                    current.id as usize
                } else {
                    0
                }
            }
        };
        // highway-env raises on a route entry that is not a lane; keep the current lane then.
        net.index(e.from, e.to, id).unwrap_or(current)
    };
    let mut k = 0;
    let mut s = longitudinal;
    let mut li = route.first().map_or(current, head);
    while route.len() - k > 1 && s > net.lane(li).length {
        s -= net.lane(li).length;
        k += 1;
        li = head(&route[k]);
    }
    let lane = net.lane(li);
    (lane.position(s, lateral), lane.heading_at(s))
}

/// `ControlledVehicle.predict_trajectory_constant_speed(np.arange(0.25, 3, 0.25))`.
fn predict_trajectory_constant_speed(net: &RoadNetwork, v: &Vehicle) -> Prediction {
    let s0 = net.lane(v.lane_index).local_coordinates(v.position).0;
    let own = [RouteEntry::from(v.lane_index)];
    let route: &[RouteEntry] = match &v.route {
        Some(r) if !r.is_empty() => r,
        _ => &own,
    };
    let mut out = [([0.0; 2], 0.0); HORIZON_STEPS];
    for (k, slot) in out.iter_mut().enumerate() {
        let t = 0.25 * (k + 1) as f64;
        *slot = position_heading_along_route(net, route, s0 + v.speed * t, 0.0, v.lane_index);
    }
    out
}

/// `RegulatedRoad.is_conflict_possible(v1, v2)` on their predictions.
fn is_conflict_possible(p1: &Prediction, p2: &Prediction) -> bool {
    let (l, w) = (1.5 * LENGTH, 0.9 * WIDTH);
    for (&(a, ha), &(b, hb)) in p1.iter().zip(p2.iter()) {
        // Fast spherical pre-check
        if norm(sub(b, a)) > LENGTH {
            continue;
        }
        if rotated_rectangles_intersect((a, l, w, ha), (b, l, w, hb)) {
            return true;
        }
    }
    false
}

/// `RegulatedRoad.respect_priorities(v1, v2)`: the index of the vehicle that yields.
fn respect_priorities(net: &RoadNetwork, vehicles: &[Vehicle], i: usize, j: usize) -> usize {
    let (v1, v2) = (&vehicles[i], &vehicles[j]);
    let (p1, p2) = (net.lane(v1.lane_index).priority, net.lane(v2.lane_index).priority);
    if p1 > p2 {
        j
    } else if p1 < p2 {
        i
    } else if front_distance_to(v1, v2) > front_distance_to(v2, v1) {
        // The vehicle behind should yield
        i
    } else {
        j
    }
}

/// `RoadObject.front_distance_to(other)`: `direction.dot(other.position - position)`.
fn front_distance_to(a: &Vehicle, b: &Vehicle) -> f64 {
    dot(a.direction(), sub(b.position, a.position))
}

/// A rectangle `(center, length, width, angle)`.
type Rect = (V2, f64, f64, f64);

/// `utils.rotated_rectangles_intersect(rect1, rect2)`.
pub fn rotated_rectangles_intersect(r1: Rect, r2: Rect) -> bool {
    has_corner_inside(r1, r2) || has_corner_inside(r2, r1)
}

/// `utils.has_corner_inside(rect1, rect2)`: a corner, edge midpoint or the center of `rect1`
/// is inside `rect2`.
fn has_corner_inside(r1: Rect, r2: Rect) -> bool {
    rect_corners(r1).iter().any(|&p| point_in_rotated_rectangle(p, r2))
}

/// `utils.rect_corners(center, length, width, angle, include_midpoints=True,
/// include_center=True)`: the 4 corners, the center, then the 4 edge midpoints.
fn rect_corners((center, length, width, angle): Rect) -> [V2; 9] {
    let half_l = [length / 2.0, 0.0];
    let half_w = [0.0, width / 2.0];
    let neg = |a: V2| [-a[0], -a[1]];
    let add = |a: V2, b: V2| [a[0] + b[0], a[1] + b[1]];
    let corners = [
        sub(neg(half_l), half_w),
        add(neg(half_l), half_w),
        add(half_l, half_w),
        sub(half_l, half_w),
        [0.0, 0.0],
        neg(half_l),
        half_l,
        neg(half_w),
        half_w,
    ];
    let (c, s) = (angle.cos(), angle.sin());
    // (rotation @ corners.T).T + center, rotation = [[c, -s], [s, c]] (dgemm)
    corners.map(|[x, y]| [(-s).mul_add(y, c * x) + center[0], c.mul_add(y, s * x) + center[1]])
}

/// `utils.point_in_rotated_rectangle(point, center, length, width, angle)` (highway-env
/// rotates the offset by `+angle`).
fn point_in_rotated_rectangle(point: V2, (center, length, width, angle): Rect) -> bool {
    let (c, s) = (angle.cos(), angle.sin());
    let d = sub(point, center);
    // r.dot(point - center), r = [[c, -s], [s, c]] (dgemv)
    let ru = [c.mul_add(d[0], -s * d[1]), s.mul_add(d[0], c * d[1])];
    -length / 2.0 <= ru[0] && ru[0] <= length / 2.0 && -width / 2.0 <= ru[1] && ru[1] <= width / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangles() {
        let r = |x: f64, y: f64, h: f64| ([x, y], 7.5, 1.8, h);
        assert!(rotated_rectangles_intersect(r(0.0, 0.0, 0.0), r(7.0, 0.0, 0.0)));
        assert!(!rotated_rectangles_intersect(r(0.0, 0.0, 0.0), r(0.0, 2.0, 0.0)));
        // crossing at right angles
        assert!(rotated_rectangles_intersect(r(0.0, 0.0, 0.0), r(0.0, 0.0, std::f64::consts::FRAC_PI_2)));
        assert_eq!(period(1.0 / 15.0), 7);
        assert_eq!(period(1.0), 0);
    }
}
