//! Vehicles and road objects (`highway_env.vehicle.{objects,kinematics,controller,behavior}`):
//! the kinematic bicycle model, `ControlledVehicle`'s controllers, `MDPVehicle`'s discrete speeds
//! and `IDMVehicle`'s class constants.

use crate::geom::{clip, not_zero, pymax, pymin, round_half_even, wrap_to_pi, V2};
use crate::network::{LaneIndex, RoadNetwork, RouteEntry};
use std::f64::consts::PI;

/// `Vehicle.LENGTH`.
pub const LENGTH: f64 = 5.0;
/// `Vehicle.WIDTH`.
pub const WIDTH: f64 = 2.0;
/// `Vehicle.MAX_SPEED`.
pub const MAX_SPEED: f64 = 40.0;
/// `Vehicle.MIN_SPEED`.
pub const MIN_SPEED: f64 = -40.0;
/// `ControlledVehicle.TAU_ACC`.
pub const TAU_ACC: f64 = 0.6;
pub const TAU_HEADING: f64 = 0.2;
pub const TAU_LATERAL: f64 = 0.6;
pub const DELTA_SPEED: f64 = 5.0;

#[inline]
fn tau_pursuit() -> f64 {
    0.5 * TAU_HEADING
}
#[inline]
fn kp_a() -> f64 {
    1.0 / TAU_ACC
}
#[inline]
fn kp_heading() -> f64 {
    1.0 / TAU_HEADING
}
#[inline]
fn kp_lateral() -> f64 {
    1.0 / TAU_LATERAL
}
#[inline]
fn max_steering_angle() -> f64 {
    PI / 3.0
}

/// `np.sqrt(LENGTH**2 + WIDTH**2)`.
#[inline]
pub fn diagonal(length: f64, width: f64) -> f64 {
    (length * length + width * width).sqrt()
}

/// `IDMVehicle`'s class constants in effect for an env (intersection-v0 overwrites some).
#[derive(Clone, Debug, PartialEq)]
pub struct IdmParams {
    pub acc_max: f64,
    pub comfort_acc_max: f64,
    pub comfort_acc_min: f64,
    pub distance_wanted: f64,
    pub time_wanted: f64,
    pub delta: f64,
    pub delta_range: [f64; 2],
    pub politeness: f64,
    pub lane_change_min_acc_gain: f64,
    pub lane_change_max_braking_imposed: f64,
    pub lane_change_delay: f64,
}

impl Default for IdmParams {
    /// highway-env 1.12's `IDMVehicle` class attributes.
    fn default() -> Self {
        Self {
            acc_max: 6.0,
            comfort_acc_max: 3.0,
            comfort_acc_min: -5.0,
            distance_wanted: 5.0 + LENGTH,
            time_wanted: 1.5,
            delta: 4.0,
            delta_range: [3.5, 4.5],
            politeness: 0.0,
            lane_change_min_acc_gain: 0.2,
            lane_change_max_braking_imposed: 2.0,
            lane_change_delay: 1.0,
        }
    }
}

/// `vehicle.action`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Action {
    pub steering: f64,
    pub acceleration: f64,
}

/// A `DiscreteMetaAction` label.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MetaAction {
    LaneLeft,
    Idle,
    LaneRight,
    Faster,
    Slower,
}

impl MetaAction {
    pub fn label(self) -> &'static str {
        match self {
            MetaAction::LaneLeft => "LANE_LEFT",
            MetaAction::Idle => "IDLE",
            MetaAction::LaneRight => "LANE_RIGHT",
            MetaAction::Faster => "FASTER",
            MetaAction::Slower => "SLOWER",
        }
    }
}

/// The class-specific part of a vehicle.
#[derive(Clone, Debug, PartialEq)]
pub enum Class {
    /// `MDPVehicle`: discrete target speeds.
    Mdp { speed_index: i64, target_speeds: Vec<f64> },
    /// `IDMVehicle`: decision timer, its own `DELTA`, and whether MOBIL runs.
    Idm { timer: f64, delta: f64, enable_lane_change: bool },
}

/// A vehicle of `road.vehicles`.
#[derive(Clone, Debug, PartialEq)]
pub struct Vehicle {
    pub class: Class,
    pub position: V2,
    pub heading: f64,
    pub speed: f64,
    pub lane_index: LaneIndex,
    pub target_lane_index: LaneIndex,
    pub target_speed: f64,
    pub route: Option<Vec<RouteEntry>>,
    pub action: Action,
    pub crashed: bool,
    pub hit: bool,
    pub impact: Option<V2>,
    pub check_collisions: bool,
    pub collidable: bool,
    pub solid: bool,
}

/// `MDPVehicle.speed_to_index` for a target-speed list.
pub fn speed_to_index(target_speeds: &[f64], speed: f64) -> i64 {
    let n = target_speeds.len();
    let (first, last) = (target_speeds[0], target_speeds[n - 1]);
    let x = (speed - first) / (last - first);
    clip(round_half_even(x * (n as f64 - 1.0)), 0.0, n as f64 - 1.0) as i64
}

impl Vehicle {
    fn base(net: &RoadNetwork, position: V2, heading: f64, speed: f64, class: Class) -> Self {
        let lane_index = net.closest_lane_index(position, heading);
        Self {
            class,
            position,
            heading,
            speed,
            lane_index,
            target_lane_index: lane_index,
            target_speed: speed,
            route: None,
            action: Action::default(),
            crashed: false,
            hit: false,
            impact: None,
            check_collisions: true,
            collidable: true,
            solid: true,
        }
    }

    /// `MDPVehicle(road, position, heading, speed, target_lane_index, target_speed, target_speeds, route)`.
    #[allow(clippy::too_many_arguments)]
    pub fn new_mdp(
        net: &RoadNetwork,
        position: V2,
        heading: f64,
        speed: f64,
        target_lane_index: Option<LaneIndex>,
        target_speed: Option<f64>,
        target_speeds: Vec<f64>,
        route: Option<Vec<RouteEntry>>,
    ) -> Self {
        let mut v = Self::base(net, position, heading, speed, Class::Mdp { speed_index: 0, target_speeds });
        if let Some(t) = target_lane_index {
            v.target_lane_index = t;
        }
        if let Some(ts) = target_speed.filter(|t| *t != 0.0) {
            v.target_speed = ts;
        }
        v.route = route;
        if let Class::Mdp { speed_index, target_speeds } = &mut v.class {
            *speed_index = speed_to_index(target_speeds, v.target_speed);
            v.target_speed = target_speeds[*speed_index as usize];
        }
        v
    }

    /// `IDMVehicle(road, position, heading, speed, target_lane_index, target_speed, route,
    /// enable_lane_change, timer)`; its `DELTA` starts at the class value `idm.delta`.
    #[allow(clippy::too_many_arguments)]
    pub fn new_idm(
        net: &RoadNetwork,
        idm: &IdmParams,
        position: V2,
        heading: f64,
        speed: f64,
        target_lane_index: Option<LaneIndex>,
        target_speed: Option<f64>,
        route: Option<Vec<RouteEntry>>,
        enable_lane_change: bool,
        timer: Option<f64>,
    ) -> Self {
        let mut v = Self::base(net, position, heading, speed, Class::Idm { timer: 0.0, delta: idm.delta, enable_lane_change });
        if let Some(t) = target_lane_index {
            v.target_lane_index = t;
        }
        if let Some(ts) = target_speed.filter(|t| *t != 0.0) {
            v.target_speed = ts;
        }
        v.route = route;
        let t = match timer.filter(|t| *t != 0.0) {
            Some(t) => t,
            None => crate::geom::pymod((v.position[0] + v.position[1]) * PI, idm.lane_change_delay),
        };
        if let Class::Idm { timer, .. } = &mut v.class {
            *timer = t;
        }
        v
    }

    pub fn is_idm(&self) -> bool {
        matches!(self.class, Class::Idm { .. })
    }

    /// `direction`.
    #[inline]
    pub fn direction(&self) -> V2 {
        [self.heading.cos(), self.heading.sin()]
    }
    /// `velocity` = `speed * direction`.
    #[inline]
    pub fn velocity(&self) -> V2 {
        let d = self.direction();
        [self.speed * d[0], self.speed * d[1]]
    }

    /// `plan_route_to(destination)`.
    pub fn plan_route_to(&mut self, net: &RoadNetwork, destination: crate::network::NodeId) {
        let path = net.shortest_path(self.lane_index.to, destination);
        let mut route = vec![RouteEntry::from(self.lane_index)];
        for w in path.windows(2) {
            route.push(RouteEntry { from: w[0], to: w[1], id: None });
        }
        self.route = Some(route);
    }

    /// `follow_road()`: at the end of the target lane, switch to the next one.
    pub fn follow_road(&mut self, net: &RoadNetwork) {
        if net.lane(self.target_lane_index).after_end(self.position) {
            self.target_lane_index = net.next_lane(self.target_lane_index, self.route.as_mut(), self.position);
        }
    }

    /// `steering_control(target_lane_index)`.
    pub fn steering_control(&self, net: &RoadNetwork, target: LaneIndex) -> f64 {
        let lane = net.lane(target);
        let (s, r) = lane.local_coordinates(self.position);
        let lane_next_coords = s + self.speed * tau_pursuit();
        let lane_future_heading = lane.heading_at(lane_next_coords);
        let lateral_speed_command = -kp_lateral() * r;
        let heading_command = clip(lateral_speed_command / not_zero(self.speed), -1.0, 1.0).asin();
        let heading_ref = lane_future_heading + clip(heading_command, -PI / 4.0, PI / 4.0);
        let heading_rate_command = kp_heading() * wrap_to_pi(heading_ref - self.heading);
        let slip_angle = clip(LENGTH / 2.0 / not_zero(self.speed) * heading_rate_command, -1.0, 1.0).asin();
        let steering_angle = (2.0 * slip_angle.tan()).atan();
        clip(steering_angle, -max_steering_angle(), max_steering_angle())
    }

    /// `speed_control(target_speed)`.
    #[inline]
    pub fn speed_control(&self, target_speed: f64) -> f64 {
        kp_a() * (target_speed - self.speed)
    }

    /// `ControlledVehicle.act(action)` for a lane action or `None`.
    pub fn controlled_act(&mut self, net: &RoadNetwork, action: Option<MetaAction>) {
        self.follow_road(net);
        match action {
            Some(MetaAction::Faster) => self.target_speed += DELTA_SPEED,
            Some(MetaAction::Slower) => self.target_speed -= DELTA_SPEED,
            Some(a @ (MetaAction::LaneRight | MetaAction::LaneLeft)) => {
                let t = self.target_lane_index;
                let n = net.road_len(t.from, t.to) as i64;
                let step = if a == MetaAction::LaneRight { 1 } else { -1 };
                let id = (t.id as i64 + step).clamp(0, (n - 1).max(0));
                if let Some(target) = net.index(t.from, t.to, id as usize) {
                    if net.lane(target).is_reachable_from(self.position) {
                        self.target_lane_index = target;
                    }
                }
            }
            _ => {}
        }
        let steering = self.steering_control(net, self.target_lane_index);
        let acceleration = self.speed_control(self.target_speed);
        self.action = Action { steering: clip(steering, -max_steering_angle(), max_steering_angle()), acceleration };
    }

    /// `MDPVehicle.act(action)` (and `ControlledVehicle.act` for other classes).
    pub fn mdp_act(&mut self, net: &RoadNetwork, action: Option<MetaAction>) {
        if let Class::Mdp { speed_index, target_speeds } = &mut self.class {
            let delta = match action {
                Some(MetaAction::Faster) => 1,
                Some(MetaAction::Slower) => -1,
                _ => {
                    self.controlled_act(net, action);
                    return;
                }
            };
            let idx = speed_to_index(target_speeds, self.speed) + delta;
            let idx = idx.clamp(0, target_speeds.len() as i64 - 1);
            *speed_index = idx;
            self.target_speed = target_speeds[idx as usize];
            self.controlled_act(net, None);
        } else {
            self.controlled_act(net, action);
        }
    }

    /// `Vehicle.clip_actions()`.
    #[inline]
    fn clip_actions(&mut self) {
        if self.crashed {
            self.action.steering = 0.0;
            self.action.acceleration = -self.speed;
        }
        if self.speed > MAX_SPEED {
            self.action.acceleration = pymin(self.action.acceleration, 1.0 * (MAX_SPEED - self.speed));
        } else if self.speed < MIN_SPEED {
            self.action.acceleration = pymax(self.action.acceleration, 1.0 * (MIN_SPEED - self.speed));
        }
    }

    /// `step(dt)`: `IDMVehicle` advances its timer, then the bicycle model integrates.
    pub fn step(&mut self, net: &RoadNetwork, dt: f64) {
        if let Class::Idm { timer, .. } = &mut self.class {
            *timer += dt;
        }
        self.clip_actions();
        let delta_f = self.action.steering;
        let beta = (1.0 / 2.0 * delta_f.tan()).atan();
        let hb = self.heading + beta;
        let v = [self.speed * hb.cos(), self.speed * hb.sin()];
        self.position[0] += v[0] * dt;
        self.position[1] += v[1] * dt;
        if let Some(imp) = self.impact.take() {
            self.position[0] += imp[0];
            self.position[1] += imp[1];
            self.crashed = true;
        }
        self.heading += self.speed * beta.sin() / (LENGTH / 2.0) * dt;
        self.speed += self.action.acceleration * dt;
        self.lane_index = net.closest_lane_index(self.position, self.heading);
    }

    /// `destination_direction`.
    pub fn destination_direction(&self, net: &RoadNetwork) -> V2 {
        let dest = match &self.route {
            Some(r) if !r.is_empty() => {
                let last = r[r.len() - 1];
                match net.index(last.from, last.to, last.id.unwrap_or(0) as usize) {
                    Some(li) => {
                        let l = net.lane(li);
                        l.position(l.length, 0.0)
                    }
                    None => self.position,
                }
            }
            _ => self.position,
        };
        if dest[0] != self.position[0] || dest[1] != self.position[1] {
            let d = [dest[0] - self.position[0], dest[1] - self.position[1]];
            let n = crate::geom::norm(d);
            [d[0] / n, d[1] / n]
        } else {
            [0.0, 0.0]
        }
    }

    /// `lane_offset`: `[long, lat, ang]` on the current lane.
    pub fn lane_offset(&self, net: &RoadNetwork) -> [f64; 3] {
        let lane = net.lane(self.lane_index);
        let (s, r) = lane.local_coordinates(self.position);
        [s, r, lane.local_angle(self.heading, s)]
    }

    /// `on_road`.
    pub fn on_road(&self, net: &RoadNetwork) -> bool {
        net.lane(self.lane_index).on_lane(self.position)
    }
}

/// `Obstacle` / `Landmark`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectKind {
    Obstacle,
    Landmark,
}

/// A static object of `road.objects` (`RoadObject.LENGTH = WIDTH = 2`).
#[derive(Clone, Debug, PartialEq)]
pub struct RoadObject {
    pub kind: ObjectKind,
    pub position: V2,
    pub heading: f64,
    pub speed: f64,
    pub lane_index: LaneIndex,
    pub crashed: bool,
    pub hit: bool,
    pub impact: V2,
    pub check_collisions: bool,
    pub collidable: bool,
    pub solid: bool,
}

/// `RoadObject.LENGTH`.
pub const OBJECT_LENGTH: f64 = 2.0;
/// `RoadObject.WIDTH`.
pub const OBJECT_WIDTH: f64 = 2.0;

impl RoadObject {
    /// `Obstacle(road, position, heading, speed)` / `Landmark(...)`.
    pub fn new(net: &RoadNetwork, kind: ObjectKind, position: V2, heading: f64, speed: f64) -> Self {
        Self {
            kind,
            position,
            heading,
            speed,
            lane_index: net.closest_lane_index(position, heading),
            crashed: false,
            hit: false,
            impact: [0.0, 0.0],
            check_collisions: true,
            collidable: true,
            solid: kind == ObjectKind::Obstacle,
        }
    }
    /// `RoadObject.make_on_lane(road, lane_index, longitudinal, speed)`.
    pub fn make_on_lane(net: &RoadNetwork, kind: ObjectKind, lane: LaneIndex, longitudinal: f64, speed: Option<f64>) -> Self {
        let l = net.lane(lane);
        let speed = speed.unwrap_or(l.speed_limit);
        Self::new(net, kind, l.position(longitudinal, 0.0), l.heading_at(longitudinal), speed)
    }
}
