//! The road (`highway_env.road.road.Road`): vehicles and objects on a network, their decisions
//! (`act`), dynamics and collisions (`step`), and the IDM/MOBIL models that need the neighbours.

use crate::geom::{clip, dot, norm, not_zero, pymax, pymin, sign, V2};
use crate::network::{LaneIndex, RoadNetwork};
use crate::vehicle::{
    diagonal, Action, Class, IdmParams, MetaAction, ObjectKind, RoadObject, Vehicle, LENGTH, OBJECT_LENGTH,
    OBJECT_WIDTH, WIDTH,
};
use std::cell::RefCell;
use std::sync::Arc;

/// A road entity: a vehicle or an object, by index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ent {
    Veh(usize),
    Obj(usize),
}

/// What the IDM model reads of a vehicle or object.
#[derive(Clone, Copy, Debug)]
pub struct Kin {
    pub position: V2,
    pub heading: f64,
    pub speed: f64,
    /// Flat index of its current lane.
    pub lane: u32,
    /// `target_speed` (0 for an object: `getattr(v, "target_speed", 0)`).
    pub target_speed: f64,
    /// `isinstance(v, Vehicle)`.
    pub is_vehicle: bool,
}

impl Kin {
    #[inline]
    pub fn of_vehicle(v: &Vehicle) -> Self {
        Self {
            position: v.position,
            heading: v.heading,
            speed: v.speed,
            lane: v.lane_index.flat,
            target_speed: v.target_speed,
            is_vehicle: true,
        }
    }
    #[inline]
    pub fn of_object(o: &RoadObject) -> Self {
        Self {
            position: o.position,
            heading: o.heading,
            speed: o.speed,
            lane: o.lane_index.flat,
            target_speed: 0.0,
            is_vehicle: false,
        }
    }
    #[inline]
    fn direction(&self) -> V2 {
        [self.heading.cos(), self.heading.sin()]
    }
    #[inline]
    fn velocity(&self) -> V2 {
        let d = self.direction();
        [self.speed * d[0], self.speed * d[1]]
    }
}

/// `IDMVehicle.desired_gap(ego, front)` (projected).
#[inline]
pub fn desired_gap(p: &IdmParams, ego: &Kin, front: &Kin) -> f64 {
    let d0 = p.distance_wanted;
    let tau = p.time_wanted;
    let ab = -p.comfort_acc_max * p.comfort_acc_min;
    let ev = ego.velocity();
    let fv = front.velocity();
    let dv = dot([ev[0] - fv[0], ev[1] - fv[1]], ego.direction());
    d0 + ego.speed * tau + ego.speed * dv / (2.0 * ab.sqrt())
}

/// `IDMVehicle.acceleration(ego, front)` computed by a vehicle whose `DELTA` is `delta`.
#[inline]
pub fn acceleration(net: &RoadNetwork, p: &IdmParams, delta: f64, ego: Option<&Kin>, front: Option<&Kin>) -> f64 {
    let Some(ego) = ego.filter(|e| e.is_vehicle) else {
        return 0.0;
    };
    let lane = net.lane_flat(ego.lane);
    let ets = clip(ego.target_speed, 0.0, lane.speed_limit);
    let mut acc = p.comfort_acc_max * (1.0 - (pymax(ego.speed, 0.0) / not_zero(ets).abs()).powf(delta));
    if let Some(front) = front {
        let d = lane.local_coordinates(front.position).0 - lane.local_coordinates(ego.position).0;
        let g = desired_gap(p, ego, front) / not_zero(d);
        acc -= p.comfort_acc_max * (g * g);
    }
    acc
}

/// The polygon of a rectangle (`RoadObject.polygon()`): 4 corners and the first again.
#[inline]
pub fn polygon(pos: V2, heading: f64, length: f64, width: f64) -> [V2; 5] {
    let (c, s) = (heading.cos(), heading.sin());
    let (hl, hw) = (length / 2.0, width / 2.0);
    let pts = [[-hl, -hw], [-hl, hw], [hl, hw], [hl, -hw]];
    let mut out = [[0.0; 2]; 5];
    for (k, p) in pts.iter().enumerate() {
        out[k] = [(-s).mul_add(p[1], c * p[0]) + pos[0], c.mul_add(p[1], s * p[0]) + pos[1]];
    }
    out[4] = out[0];
    out
}

#[inline]
fn project(poly: &[V2; 5], axis: V2) -> (f64, f64) {
    let mut min_p = dot(poly[0], axis);
    let mut max_p = min_p;
    for p in &poly[1..] {
        let x = dot(*p, axis);
        if x < min_p {
            min_p = x;
        }
        if x > max_p {
            max_p = x;
        }
    }
    (min_p, max_p)
}

#[inline]
fn interval_distance(min_a: f64, max_a: f64, min_b: f64, max_b: f64) -> f64 {
    if min_a < min_b {
        min_b - max_a
    } else {
        min_a - max_b
    }
}

/// `utils.are_polygons_intersecting(a, b, displacement_a, displacement_b)`:
/// (intersecting, will intersect, translation).
pub fn are_polygons_intersecting(a: &[V2; 5], b: &[V2; 5], da: V2, db: V2) -> (bool, bool, Option<V2>) {
    let mut intersecting = true;
    let mut will_intersect = true;
    let mut min_distance = f64::INFINITY;
    let mut translation_axis: Option<V2> = None;
    let dd = [da[0] - db[0], da[1] - db[1]];
    for polygon in [a, b] {
        for k in 0..4 {
            let (p1, p2) = (polygon[k], polygon[k + 1]);
            let normal = [-p2[1] + p1[1], p2[0] - p1[0]];
            let n = norm(normal);
            let normal = [normal[0] / n, normal[1] / n];
            let (mut min_a, mut max_a) = project(a, normal);
            let (min_b, max_b) = project(b, normal);
            if interval_distance(min_a, max_a, min_b, max_b) > 0.0 {
                intersecting = false;
            }
            let velocity_projection = dot(normal, dd);
            if velocity_projection < 0.0 {
                min_a += velocity_projection;
            } else {
                max_a += velocity_projection;
            }
            let distance = interval_distance(min_a, max_a, min_b, max_b);
            if distance > 0.0 {
                will_intersect = false;
            }
            if !intersecting && !will_intersect {
                break;
            }
            if distance.abs() < min_distance {
                min_distance = distance.abs();
                let ca = [((a[0][0] + a[1][0]) + a[2][0]) + a[3][0], ((a[0][1] + a[1][1]) + a[2][1]) + a[3][1]];
                let cb = [((b[0][0] + b[1][0]) + b[2][0]) + b[3][0], ((b[0][1] + b[1][1]) + b[2][1]) + b[3][1]];
                let d = [ca[0] / 4.0 - cb[0] / 4.0, ca[1] / 4.0 - cb[1] / 4.0];
                translation_axis = Some(if dot(d, normal) > 0.0 { normal } else { [-normal[0], -normal[1]] });
            }
        }
    }
    let translation = if will_intersect { translation_axis.map(|ax| [min_distance * ax[0], min_distance * ax[1]]) } else { None };
    (intersecting, will_intersect, translation)
}

/// What `handle_collisions` reads of a body.
#[derive(Clone, Copy)]
struct Body {
    pos: V2,
    heading: f64,
    speed: f64,
    length: f64,
    width: f64,
    check: bool,
    collidable: bool,
    solid: bool,
    obstacle: bool,
}

impl Body {
    fn of_vehicle(v: &Vehicle) -> Self {
        Self {
            pos: v.position,
            heading: v.heading,
            speed: v.speed,
            length: LENGTH,
            width: WIDTH,
            check: v.check_collisions,
            collidable: v.collidable,
            solid: v.solid,
            obstacle: false,
        }
    }
    fn of_object(o: &RoadObject) -> Self {
        Self {
            pos: o.position,
            heading: o.heading,
            speed: o.speed,
            length: OBJECT_LENGTH,
            width: OBJECT_WIDTH,
            check: o.check_collisions,
            collidable: o.collidable,
            solid: o.solid,
            obstacle: o.kind == ObjectKind::Obstacle,
        }
    }
    #[inline]
    fn velocity_dt(&self, dt: f64) -> V2 {
        let d = [self.heading.cos(), self.heading.sin()];
        [self.speed * d[0] * dt, self.speed * d[1] * dt]
    }
}

/// The effects of one `a.handle_collisions(b, dt)`.
#[derive(Default)]
struct Outcome {
    impact_a: Option<V2>,
    impact_b: Option<V2>,
    crash: bool,
    hit_a: bool,
    hit_b: bool,
}

fn collide(a: &Body, b: &Body, dt: f64) -> Option<Outcome> {
    if !(a.check || b.check) || !(a.collidable && b.collidable) {
        return None;
    }
    let bound = (diagonal(a.length, a.width) + diagonal(b.length, b.width)) / 2.0 + a.speed * dt;
    let (dx, dy) = (b.pos[0] - a.pos[0], b.pos[1] - a.pos[1]);
    // norm([dx, dy]) >= |dx| (1 - 2^-52) and >= |dy| (1 - 2^-52): far apart on one axis is far
    // apart for the exact test below too
    if dx.abs() - 1.0 > bound || dy.abs() - 1.0 > bound {
        return None;
    }
    if norm([dx, dy]) > bound {
        return None;
    }
    let pa = polygon(a.pos, a.heading, a.length, a.width);
    let pb = polygon(b.pos, b.heading, b.length, b.width);
    let (intersecting, will_intersect, transition) = are_polygons_intersecting(&pa, &pb, a.velocity_dt(dt), b.velocity_dt(dt));
    let mut out = Outcome::default();
    if will_intersect && a.solid && b.solid {
        let t = transition.unwrap_or([0.0, 0.0]);
        if b.obstacle {
            out.impact_a = Some(t);
        } else if a.obstacle {
            out.impact_b = Some(t);
        } else {
            out.impact_a = Some([t[0] / 2.0, t[1] / 2.0]);
            out.impact_b = Some([-t[0] / 2.0, -t[1] / 2.0]);
        }
    }
    if intersecting {
        out.crash = a.solid && b.solid;
        out.hit_a = !a.solid;
        out.hit_b = !b.solid;
    }
    Some(out)
}

/// Per-frame cache of every entity's lane coordinates on the lanes the neighbour searches look
/// at: positions do not change during `road.act()`, so each `(lane, entity)` pair is computed once
/// per frame (the same floats as computing it on each use).
#[derive(Clone, Debug, Default)]
struct LaneCache {
    stamp: u64,
    /// Per flat lane: (stamp of validity, per entity (s, on_lane with margin 1)); entities are the
    /// vehicles then the objects.
    cols: Vec<(u64, Vec<(f64, bool)>)>,
    /// Per flat lane: the entities on it (margin 1), ascending, with their `s`.
    on: Vec<Vec<(u32, f64)>>,
    /// Per entity: `direction` = `[cos(heading), sin(heading)]`, valid when `dirs_stamp == stamp`.
    dirs: Vec<V2>,
    dirs_stamp: u64,
}

thread_local! {
    /// The lane cache of the `act()` running on this thread (reused across roads: each `act()`
    /// starts by invalidating it).
    static CACHE: RefCell<LaneCache> = RefCell::new(LaneCache::default());
}

/// Free-road IDM terms already computed in one vehicle's decision, by vehicle index.
#[derive(Default)]
struct AccMemo {
    keys: [usize; 4],
    vals: [f64; 4],
    n: usize,
}

impl AccMemo {
    #[inline]
    fn get(&self, e: usize) -> Option<f64> {
        (0..self.n).find(|&k| self.keys[k] == e).map(|k| self.vals[k])
    }
    #[inline]
    fn put(&mut self, e: usize, x: f64) {
        if self.n < 4 {
            self.keys[self.n] = e;
            self.vals[self.n] = x;
            self.n += 1;
        }
    }
}

/// The road: network, vehicles (`road.vehicles`, in order) and objects (`road.objects`).
#[derive(Clone, Debug)]
pub struct Road {
    pub network: Arc<RoadNetwork>,
    pub vehicles: Vec<Vehicle>,
    pub objects: Vec<RoadObject>,
    /// `neighbour_vehicles_connected_lanes`.
    pub connected_lanes: bool,
}

/// What an IDM vehicle decided in `act()`.
struct Decision {
    target: LaneIndex,
    timer: f64,
    action: Action,
    route: Option<Option<Vec<crate::network::RouteEntry>>>,
}

/// `Road.neighbour_vehicles`' update for one entity at `s_v` along the lane: the nearest ahead
/// (`s <= s_v`) and the nearest behind (`s_v < s`) of `s`, the first of equals kept.
#[inline]
fn keep_nearest(s: f64, s_v: f64, ent: Ent, front: (&mut Option<f64>, &mut Option<Ent>), rear: (&mut Option<f64>, &mut Option<Ent>)) {
    if s <= s_v && front.0.is_none_or(|sf| s_v <= sf) {
        *front.0 = Some(s_v);
        *front.1 = Some(ent);
    }
    if s_v < s && rear.0.is_none_or(|sr| s_v > sr) {
        *rear.0 = Some(s_v);
        *rear.1 = Some(ent);
    }
}

impl Road {
    /// An empty road on `network` (shared between the scenario and its resets).
    pub fn new(network: Arc<RoadNetwork>, connected_lanes: bool) -> Self {
        Self { network, vehicles: Vec::new(), objects: Vec::new(), connected_lanes }
    }

    #[inline]
    pub fn kin(&self, e: Ent) -> Kin {
        match e {
            Ent::Veh(i) => Kin::of_vehicle(&self.vehicles[i]),
            Ent::Obj(i) => Kin::of_object(&self.objects[i]),
        }
    }

    fn ensure_column(&self, cache: &mut LaneCache, flat: u32) {
        let net = &*self.network;
        let n = self.vehicles.len() + self.objects.len();
        if cache.cols.len() < net.lane_count() {
            cache.cols.resize_with(net.lane_count(), || (u64::MAX, Vec::new()));
            cache.on.resize_with(net.lane_count(), Vec::new);
        }
        let stamp = cache.stamp;
        let (st, col) = &mut cache.cols[flat as usize];
        if *st == stamp && col.len() == n {
            return;
        }
        let on = &mut cache.on[flat as usize];
        let lane = net.lane_flat(flat);
        col.clear();
        on.clear();
        let positions = self.vehicles.iter().map(|v| v.position).chain(self.objects.iter().map(|o| o.position));
        for (e, p) in positions.enumerate() {
            let (s, r) = lane.local_coordinates(p);
            let is_on = lane.on_lane_at(s, r, 1.0);
            col.push((s, is_on));
            if is_on {
                on.push((e as u32, s));
            }
        }
        *st = stamp;
    }

    /// `neighbour_vehicles(vehicle, lane_index)` for the vehicle at index `me`: its (front, rear)
    /// on `lane_index`.
    pub fn neighbour_vehicles(&self, me: usize, lane_index: LaneIndex) -> (Option<Ent>, Option<Ent>) {
        let mut cache = LaneCache::default();
        self.neighbours_cached(&mut cache, me, lane_index)
    }

    #[allow(clippy::needless_range_loop)]
    fn neighbours_cached(&self, cache: &mut LaneCache, me: usize, lane_index: LaneIndex) -> (Option<Ent>, Option<Ent>) {
        let net = &*self.network;
        let lane = net.lane(lane_index);
        self.ensure_column(cache, lane_index.flat);
        let s = cache.cols[lane_index.flat as usize].1[me].0;
        let mut s_front: Option<f64> = None;
        let mut s_rear: Option<f64> = None;
        let mut v_front = None;
        let mut v_rear = None;
        let nv = self.vehicles.len();
        let mut offsets: Vec<(u32, f64)> = Vec::new();
        if self.connected_lanes {
            let id = lane_index.id as usize;
            for (_, next_lanes) in net.next_roads(lane_index.to) {
                if id < next_lanes.len() {
                    offsets.push((next_lanes[id], lane.length));
                } else if !next_lanes.is_empty() {
                    offsets.push((next_lanes[0], lane.length));
                }
            }
            for &f in net.from_nodes() {
                if let Some(prev_lanes) = net.road(f, lane_index.from) {
                    let prev = if id < prev_lanes.len() {
                        prev_lanes[id]
                    } else if !prev_lanes.is_empty() {
                        prev_lanes[0]
                    } else {
                        continue;
                    };
                    offsets.push((prev, -net.lane_flat(prev).length));
                }
            }
            for &(flat, _) in &offsets {
                self.ensure_column(cache, flat);
            }
        }
        if offsets.is_empty() {
            // only the lane itself: scan the entities on it, in entity order
            for &(e, s_v) in &cache.on[lane_index.flat as usize] {
                let e = e as usize;
                if e == me || (e >= nv && self.objects[e - nv].kind == ObjectKind::Landmark) {
                    continue;
                }
                let s_v = s_v + 0.0;
                let ent = if e < nv { Ent::Veh(e) } else { Ent::Obj(e - nv) };
                keep_nearest(s, s_v, ent, (&mut s_front, &mut v_front), (&mut s_rear, &mut v_rear));
            }
            return (v_front, v_rear);
        }
        let main = &cache.cols[lane_index.flat as usize].1;
        let n = main.len();
        for e in 0..n {
            if e == me || (e >= nv && self.objects[e - nv].kind == ObjectKind::Landmark) {
                continue;
            }
            let (mut s_v, mut on) = main[e];
            if !on {
                for &(flat, off) in &offsets {
                    let (sv, o) = cache.cols[flat as usize].1[e];
                    if o {
                        s_v = sv + off;
                        on = true;
                        break;
                    }
                }
                if !on {
                    continue;
                }
            } else {
                s_v += 0.0;
            }
            let ent = if e < nv { Ent::Veh(e) } else { Ent::Obj(e - nv) };
            keep_nearest(s, s_v, ent, (&mut s_front, &mut v_front), (&mut s_rear, &mut v_rear));
        }
        (v_front, v_rear)
    }

    /// `road.act()`: every vehicle decides, in order (later vehicles see earlier decisions).
    pub fn act(&mut self, idm: &IdmParams) {
        CACHE.with(|c| match c.try_borrow_mut() {
            Ok(mut cache) => {
                cache.stamp = cache.stamp.wrapping_add(1);
                self.act_with(idm, &mut cache);
            }
            Err(_) => self.act_with(idm, &mut LaneCache::default()),
        });
    }

    fn act_with(&mut self, idm: &IdmParams, cache: &mut LaneCache) {
        let n = self.vehicles.len();
        for i in 0..n {
            if self.vehicles[i].is_idm() {
                if let Some(d) = self.idm_act(cache, i, idm) {
                    let v = &mut self.vehicles[i];
                    v.target_lane_index = d.target;
                    if let Class::Idm { timer, .. } = &mut v.class {
                        *timer = d.timer;
                    }
                    v.action = d.action;
                    if let Some(r) = d.route {
                        v.route = r;
                    }
                }
            } else {
                let net = &*self.network;
                self.vehicles[i].mdp_act(net, None);
            }
        }
    }

    #[allow(clippy::needless_range_loop)]
    /// `road.step(dt)`: integrate, then `handle_collisions` over ordered pairs and objects.
    pub fn step(&mut self, dt: f64) {
        let net = &*self.network;
        for v in self.vehicles.iter_mut() {
            v.step(net, dt);
        }
        let n = self.vehicles.len();
        let vdiag = diagonal(LENGTH, WIDTH);
        // per vehicle: x, y, half its diagonal plus the distance it covers in dt (the part of the
        // spherical pre-check bound that is its own), flags
        let mut pre: Vec<(f64, f64, f64, bool, bool)> = Vec::with_capacity(n);
        for v in &self.vehicles {
            pre.push((v.position[0], v.position[1], vdiag / 2.0 + v.speed * dt, v.check_collisions, v.collidable));
        }
        for i in 0..n {
            let (xi, yi, reach_i, check_i, collidable_i) = pre[i];
            for j in i + 1..n {
                let (xj, yj, _, check_j, collidable_j) = pre[j];
                if !(check_i || check_j) || !(collidable_i && collidable_j) {
                    continue;
                }
                // collide()'s pre-filter, conservatively (bound >= reach_i + vdiag / 2 - tiny)
                if (xj - xi).abs() - 2.0 > reach_i + vdiag / 2.0 || (yj - yi).abs() - 2.0 > reach_i + vdiag / 2.0 {
                    continue;
                }
                let (a, b) = (Body::of_vehicle(&self.vehicles[i]), Body::of_vehicle(&self.vehicles[j]));
                if let Some(o) = collide(&a, &b, dt) {
                    let (lo, hi) = self.vehicles.split_at_mut(j);
                    apply_vehicle(&mut lo[i], o.impact_a, o.crash, o.hit_a);
                    apply_vehicle(&mut hi[0], o.impact_b, o.crash, o.hit_b);
                }
            }
            for k in 0..self.objects.len() {
                let (a, b) = (Body::of_vehicle(&self.vehicles[i]), Body::of_object(&self.objects[k]));
                if let Some(o) = collide(&a, &b, dt) {
                    apply_vehicle(&mut self.vehicles[i], o.impact_a, o.crash, o.hit_a);
                    let ob = &mut self.objects[k];
                    if let Some(t) = o.impact_b {
                        ob.impact = t;
                    }
                    if o.crash {
                        ob.crashed = true;
                    }
                    if o.hit_b {
                        ob.hit = true;
                    }
                }
            }
        }
    }

    /// `IDMVehicle.act()` for vehicle `i` (`None`: crashed, no decision).
    fn idm_act(&self, cache: &mut LaneCache, i: usize, p: &IdmParams) -> Option<Decision> {
        let me = &self.vehicles[i];
        if me.crashed {
            return None;
        }
        let net = &*self.network;
        let (mut timer, delta, lane_change) = match me.class {
            Class::Idm { timer, delta, enable_lane_change } => (timer, delta, enable_lane_change),
            Class::Mdp { .. } => (0.0, p.delta, false),
        };
        // follow_road
        let mut target = me.target_lane_index;
        let mut route_out = None;
        if net.lane(target).after_end(me.position) {
            let mut route = me.route.clone();
            target = net.next_lane(target, route.as_mut(), me.position);
            route_out = Some(route);
        }
        let route = match &route_out {
            Some(r) => r.as_deref(),
            None => me.route.as_deref(),
        };
        let memo = &mut AccMemo::default();
        if lane_change {
            self.change_lane_policy(cache, memo, i, me, &mut target, &mut timer, route, p, delta);
        }
        let max_steer = std::f64::consts::PI / 3.0;
        let steering = clip(me.steering_control(net, target), -max_steer, max_steer);
        let (front, _) = self.neighbours_cached(cache, i, me.lane_index);
        let mut acc = self.acc(cache, memo, p, delta, Some(Ent::Veh(i)), front);
        if me.lane_index != target {
            let (front, _) = self.neighbours_cached(cache, i, target);
            let t = self.acc(cache, memo, p, delta, Some(Ent::Veh(i)), front);
            acc = pymin(acc, t);
        }
        let acc = clip(acc, -p.acc_max, p.acc_max);
        Some(Decision { target, timer, action: Action { steering, acceleration: acc }, route: route_out })
    }

    /// `IDMVehicle.change_lane_policy()`.
    #[allow(clippy::too_many_arguments)]
    fn change_lane_policy(
        &self,
        cache: &mut LaneCache,
        memo: &mut AccMemo,
        i: usize,
        me: &Vehicle,
        target: &mut LaneIndex,
        timer: &mut f64,
        route: Option<&[crate::network::RouteEntry]>,
        p: &IdmParams,
        delta: f64,
    ) {
        let net = &*self.network;
        if me.lane_index != *target {
            if me.lane_index.same_road(target) {
                let lane = net.lane(me.lane_index);
                let me_kin = Kin::of_vehicle(me);
                for (j, v) in self.vehicles.iter().enumerate() {
                    if j != i && v.lane_index != *target && v.target_lane_index == *target {
                        let d = lane.local_coordinates(v.position).0 - lane.local_coordinates(me.position).0;
                        let d_star = desired_gap(p, &me_kin, &Kin::of_vehicle(v));
                        if 0.0 < d && d < d_star {
                            *target = me.lane_index;
                            break;
                        }
                    }
                }
            }
            return;
        }
        // `not do_every(delay, timer)` (a NaN timer does not fire)
        if p.lane_change_delay.partial_cmp(timer) != Some(std::cmp::Ordering::Less) {
            return;
        }
        *timer = 0.0;
        let (sides, n) = net.side_lanes(me.lane_index);
        for lane_index in sides.iter().take(n).flatten().copied() {
            if !net.lane(lane_index).is_reachable_from(me.position) {
                continue;
            }
            if me.speed.abs() < 1.0 {
                continue;
            }
            if self.mobil(cache, memo, i, me, *target, route, lane_index, p, delta) {
                *target = lane_index;
            }
        }
    }

    /// `IDMVehicle.mobil(lane_index)`.
    #[allow(clippy::too_many_arguments)]
    fn mobil(
        &self,
        cache: &mut LaneCache,
        memo: &mut AccMemo,
        i: usize,
        me: &Vehicle,
        target: LaneIndex,
        route: Option<&[crate::network::RouteEntry]>,
        lane_index: LaneIndex,
        p: &IdmParams,
        delta: f64,
    ) -> bool {
        let me_e = Some(Ent::Veh(i));
        let (new_preceding, new_following) = self.neighbours_cached(cache, i, lane_index);
        let new_following_a = self.acc(cache, memo, p, delta, new_following, new_preceding);
        let new_following_pred_a = self.acc(cache, memo, p, delta, new_following, me_e);
        if new_following_pred_a < -p.lane_change_max_braking_imposed {
            return false;
        }
        let (old_preceding, old_following) = self.neighbours_cached(cache, i, me.lane_index);
        let self_pred_a = self.acc(cache, memo, p, delta, me_e, new_preceding);
        let route_id = route.and_then(|r| r.first()).and_then(|r0| r0.id);
        if let Some(rid) = route_id {
            let t = target.id as f64;
            // wrong direction, or unsafe braking required
            if sign(lane_index.id as f64 - t) != sign(rid as f64 - t) || self_pred_a < -p.lane_change_max_braking_imposed {
                return false;
            }
        } else {
            let self_a = self.acc(cache, memo, p, delta, me_e, old_preceding);
            let old_following_a = self.acc(cache, memo, p, delta, old_following, me_e);
            let old_following_pred_a = self.acc(cache, memo, p, delta, old_following, old_preceding);
            let jerk = self_pred_a - self_a
                + p.politeness * (new_following_pred_a - new_following_a + old_following_pred_a - old_following_a);
            if jerk < p.lane_change_min_acc_gain {
                return false;
            }
        }
        true
    }

    /// [`acceleration`] of `ego` behind `front` (entities of this road) for a vehicle whose
    /// `DELTA` is `delta`, reusing the free-road term of an ego already seen in this decision and
    /// the cached lane coordinates (the same floats).
    fn acc(&self, cache: &mut LaneCache, memo: &mut AccMemo, p: &IdmParams, delta: f64, ego: Option<Ent>, front: Option<Ent>) -> f64 {
        let Some(Ent::Veh(e)) = ego else {
            return 0.0;
        };
        let net = &*self.network;
        let v = &self.vehicles[e];
        let lane = net.lane(v.lane_index);
        let free = match memo.get(e) {
            Some(x) => x,
            None => {
                let ets = clip(v.target_speed, 0.0, lane.speed_limit);
                let x = p.comfort_acc_max * (1.0 - (pymax(v.speed, 0.0) / not_zero(ets).abs()).powf(delta));
                memo.put(e, x);
                x
            }
        };
        let mut acc = free;
        if let Some(f) = front {
            self.ensure_column(cache, v.lane_index.flat);
            let col = &cache.cols[v.lane_index.flat as usize].1;
            let nv = self.vehicles.len();
            let fi = match f {
                Ent::Veh(j) => j,
                Ent::Obj(k) => nv + k,
            };
            let d = col[fi].0 - col[e].0;
            if cache.dirs_stamp != cache.stamp || cache.dirs.len() != col.len() {
                cache.dirs.clear();
                let headings = self.vehicles.iter().map(|v| v.heading).chain(self.objects.iter().map(|o| o.heading));
                cache.dirs.extend(headings.map(|h| [h.cos(), h.sin()]));
                cache.dirs_stamp = cache.stamp;
            }
            let (ed, fd) = (cache.dirs[e], cache.dirs[fi]);
            let fs = match f {
                Ent::Veh(j) => self.vehicles[j].speed,
                Ent::Obj(k) => self.objects[k].speed,
            };
            // desired_gap(ego, front) with the directions of this frame
            let ev = [v.speed * ed[0], v.speed * ed[1]];
            let fv = [fs * fd[0], fs * fd[1]];
            let dv = dot([ev[0] - fv[0], ev[1] - fv[1]], ed);
            let ab = -p.comfort_acc_max * p.comfort_acc_min;
            let d_star = p.distance_wanted + v.speed * p.time_wanted + v.speed * dv / (2.0 * ab.sqrt());
            let g = d_star / not_zero(d);
            acc -= p.comfort_acc_max * (g * g);
        }
        acc
    }

    /// `ego.act(meta_action)` for the controlled vehicle at `i` (`DiscreteMetaAction.act`).
    pub fn act_controlled(&mut self, i: usize, action: MetaAction) {
        let net = &*self.network;
        self.vehicles[i].mdp_act(net, Some(action));
    }
}

fn apply_vehicle(v: &mut Vehicle, impact: Option<V2>, crash: bool, hit: bool) {
    if let Some(t) = impact {
        v.impact = Some(t);
    }
    if crash {
        v.crashed = true;
    }
    if hit {
        v.hit = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygons_overlap_and_separate() {
        let a = polygon([0.0, 0.0], 0.0, 5.0, 2.0);
        let b = polygon([4.0, 0.5], 0.0, 5.0, 2.0);
        let (i, w, t) = are_polygons_intersecting(&a, &b, [0.0, 0.0], [0.0, 0.0]);
        assert!(i && w);
        let t = t.unwrap_or([0.0, 0.0]);
        assert!((t[0].abs() + t[1].abs() - 1.0).abs() < 1e-12, "{t:?}");
        let c = polygon([10.0, 0.0], 0.3, 5.0, 2.0);
        let (i, w, t) = are_polygons_intersecting(&a, &c, [0.0, 0.0], [0.0, 0.0]);
        assert!(!i && !w && t.is_none());
        // closing in fast: will intersect, not yet intersecting
        let (i, w, _) = are_polygons_intersecting(&a, &c, [6.0, 0.0], [0.0, 0.0]);
        assert!(!i && w);
    }

    #[test]
    fn idm_free_road_and_follow() {
        let net = RoadNetwork::straight_road_network(2, 0.0, 10000.0, 0.0, 30.0, ("0", "1"), None);
        let p = IdmParams::default();
        let lane = net.index_by_name("0", "1", 0).unwrap_or_else(|| unreachable!());
        let ego = Kin { position: [100.0, 0.0], heading: 0.0, speed: 20.0, lane: lane.flat, target_speed: 30.0, is_vehicle: true };
        let free = acceleration(&net, &p, 4.0, Some(&ego), None);
        let expect = 3.0 * (1.0 - (20.0f64 / 30.0).powf(4.0));
        assert_eq!(free, expect);
        let front = Kin { position: [120.0, 0.0], speed: 15.0, ..ego };
        let follow = acceleration(&net, &p, 4.0, Some(&ego), Some(&front));
        assert!(follow < free);
        assert_eq!(acceleration(&net, &p, 4.0, None, Some(&front)), 0.0);
        let obj = Kin { is_vehicle: false, ..ego };
        assert_eq!(acceleration(&net, &p, 4.0, Some(&obj), None), 0.0);
    }
}
