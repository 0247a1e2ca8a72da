//! Lanes (`highway_env.road.lane`): straight, sinusoidal and circular, with highway-env's
//! float operation order.

use crate::geom::{dot, norm, pymax, wrap_to_pi, V2};
use std::f64::consts::PI;

/// `AbstractLane.DEFAULT_WIDTH`.
pub const DEFAULT_WIDTH: f64 = 4.0;
/// `AbstractLane.VEHICLE_LENGTH`.
pub const VEHICLE_LENGTH: f64 = 5.0;

/// `LineType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineType {
    None = 0,
    Striped = 1,
    Continuous = 2,
    ContinuousLine = 3,
}

/// A straight segment (also the base of a sine lane).
#[derive(Clone, Debug, PartialEq)]
pub struct Straight {
    pub start: V2,
    pub end: V2,
    pub heading: f64,
    pub direction: V2,
    pub direction_lateral: V2,
}

impl Straight {
    fn new(start: V2, end: V2) -> (Self, f64) {
        let heading = (end[1] - start[1]).atan2(end[0] - start[0]);
        let d = [end[0] - start[0], end[1] - start[1]];
        let length = norm(d);
        let direction = [d[0] / length, d[1] / length];
        let direction_lateral = [-direction[1], direction[0]];
        (Self { start, end, heading, direction, direction_lateral }, length)
    }
    #[inline]
    fn position(&self, s: f64, r: f64) -> V2 {
        [
            self.start[0] + s * self.direction[0] + r * self.direction_lateral[0],
            self.start[1] + s * self.direction[1] + r * self.direction_lateral[1],
        ]
    }
    #[inline]
    fn local(&self, p: V2) -> (f64, f64) {
        let delta = [p[0] - self.start[0], p[1] - self.start[1]];
        (dot(delta, self.direction), dot(delta, self.direction_lateral))
    }
}

/// The geometry of a lane.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    Straight(Straight),
    Sine { base: Straight, amplitude: f64, pulsation: f64, phase: f64 },
    Circular { center: V2, radius: f64, start_phase: f64, end_phase: f64, clockwise: bool, direction: f64 },
}

/// A lane: its central curve, width, lines, and traffic rules.
#[derive(Clone, Debug, PartialEq)]
pub struct Lane {
    pub geometry: Geometry,
    pub length: f64,
    pub width: f64,
    pub line_types: [LineType; 2],
    pub forbidden: bool,
    pub speed_limit: f64,
    pub priority: i64,
}

/// The keyword arguments every lane constructor takes (highway-env's defaults in `Default`).
#[derive(Clone, Debug, PartialEq)]
pub struct LaneOptions {
    pub width: f64,
    pub line_types: [LineType; 2],
    pub forbidden: bool,
    pub speed_limit: f64,
    pub priority: i64,
}

impl Default for LaneOptions {
    fn default() -> Self {
        Self {
            width: DEFAULT_WIDTH,
            line_types: [LineType::Striped, LineType::Striped],
            forbidden: false,
            speed_limit: 20.0,
            priority: 0,
        }
    }
}

impl Lane {
    /// `StraightLane(start, end, ...)`.
    pub fn straight(start: V2, end: V2, o: LaneOptions) -> Self {
        let (base, length) = Straight::new(start, end);
        Self::with(Geometry::Straight(base), length, o)
    }
    /// `SineLane(start, end, amplitude, pulsation, phase, ...)`.
    pub fn sine(start: V2, end: V2, amplitude: f64, pulsation: f64, phase: f64, o: LaneOptions) -> Self {
        let (base, length) = Straight::new(start, end);
        Self::with(Geometry::Sine { base, amplitude, pulsation, phase }, length, o)
    }
    /// `CircularLane(center, radius, start_phase, end_phase, clockwise, ...)`.
    pub fn circular(center: V2, radius: f64, start_phase: f64, end_phase: f64, clockwise: bool, o: LaneOptions) -> Self {
        let direction = if clockwise { 1.0 } else { -1.0 };
        let length = radius * (end_phase - start_phase) * direction;
        Self::with(Geometry::Circular { center, radius, start_phase, end_phase, clockwise, direction }, length, o)
    }
    fn with(geometry: Geometry, length: f64, o: LaneOptions) -> Self {
        Self {
            geometry,
            length,
            width: o.width,
            line_types: o.line_types,
            forbidden: o.forbidden,
            speed_limit: o.speed_limit,
            priority: o.priority,
        }
    }

    /// World position of lane coordinates `(s, r)`.
    #[inline]
    pub fn position(&self, s: f64, r: f64) -> V2 {
        match &self.geometry {
            Geometry::Straight(b) => b.position(s, r),
            Geometry::Sine { base, amplitude, pulsation, phase } => {
                base.position(s, r + amplitude * (pulsation * s + phase).sin())
            }
            Geometry::Circular { center, radius, start_phase, direction, .. } => {
                let phi = direction * s / radius + start_phase;
                let k = radius - r * direction;
                [center[0] + k * phi.cos(), center[1] + k * phi.sin()]
            }
        }
    }

    /// Lane coordinates `(longitudinal, lateral)` of a world position.
    #[inline]
    pub fn local_coordinates(&self, p: V2) -> (f64, f64) {
        match &self.geometry {
            Geometry::Straight(b) => b.local(p),
            Geometry::Sine { base, amplitude, pulsation, phase } => {
                let (s, r) = base.local(p);
                (s, r - amplitude * (pulsation * s + phase).sin())
            }
            Geometry::Circular { center, radius, start_phase, direction, .. } => {
                let delta = [p[0] - center[0], p[1] - center[1]];
                let phi = delta[1].atan2(delta[0]);
                let phi = start_phase + wrap_to_pi(phi - start_phase);
                let r = norm(delta);
                (direction * (phi - start_phase) * radius, direction * (radius - r))
            }
        }
    }

    /// Lane heading at longitudinal coordinate `s`.
    #[inline]
    pub fn heading_at(&self, s: f64) -> f64 {
        match &self.geometry {
            Geometry::Straight(b) => b.heading,
            Geometry::Sine { base, amplitude, pulsation, phase } => {
                base.heading + (amplitude * pulsation * (pulsation * s + phase).cos()).atan()
            }
            Geometry::Circular { radius, start_phase, direction, .. } => {
                let phi = direction * s / radius + start_phase;
                phi + PI / 2.0 * direction
            }
        }
    }

    #[inline]
    pub fn width_at(&self, _s: f64) -> f64 {
        self.width
    }

    /// `on_lane(position, longitudinal, lateral, margin)` with known coordinates.
    #[inline]
    pub fn on_lane_at(&self, s: f64, r: f64, margin: f64) -> bool {
        r.abs() <= self.width_at(s) / 2.0 + margin && -VEHICLE_LENGTH <= s && s < self.length + VEHICLE_LENGTH
    }

    /// `on_lane(position)`.
    pub fn on_lane(&self, p: V2) -> bool {
        let (s, r) = self.local_coordinates(p);
        self.on_lane_at(s, r, 0.0)
    }

    /// `is_reachable_from(position)`.
    pub fn is_reachable_from(&self, p: V2) -> bool {
        if self.forbidden {
            return false;
        }
        let (s, r) = self.local_coordinates(p);
        r.abs() <= 2.0 * self.width_at(s) && 0.0 <= s && s < self.length + VEHICLE_LENGTH
    }

    /// `after_end(position)`.
    pub fn after_end(&self, p: V2) -> bool {
        let (s, _) = self.local_coordinates(p);
        s > self.length - VEHICLE_LENGTH / 2.0
    }

    /// `distance(position)`: L1 distance to the lane.
    pub fn distance(&self, p: V2) -> f64 {
        let (s, r) = self.local_coordinates(p);
        r.abs() + pymax(s - self.length, 0.0) + pymax(0.0 - s, 0.0)
    }

    /// `distance_with_heading(position, heading, heading_weight=1.0)`.
    #[inline]
    pub fn distance_with_heading(&self, p: V2, heading: f64) -> f64 {
        let (s, r) = self.local_coordinates(p);
        let angle = self.local_angle(heading, s).abs();
        r.abs() + pymax(s - self.length, 0.0) + pymax(0.0 - s, 0.0) + 1.0 * angle
    }

    /// `local_angle(heading, long_offset)`.
    #[inline]
    pub fn local_angle(&self, heading: f64, s: f64) -> f64 {
        wrap_to_pi(heading - self.heading_at(s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_round_trip() {
        let l = Lane::straight([0.0, 4.0], [10000.0, 4.0], LaneOptions::default());
        assert_eq!(l.length, 10000.0);
        let p = l.position(123.5, 0.75);
        assert_eq!(p, [123.5, 4.75]);
        assert_eq!(l.local_coordinates(p), (123.5, 0.75));
        assert!(l.on_lane(p));
        assert!(!l.on_lane([123.5, 7.0]));
        assert!(l.is_reachable_from([0.0, 11.9]));
        assert!(!l.is_reachable_from([-0.1, 4.0]));
        assert_eq!(l.distance([-3.0, 5.0]), 4.0);
    }

    #[test]
    fn circular_coordinates() {
        let l = Lane::circular([0.0, 0.0], 10.0, 0.0, PI / 2.0, true, LaneOptions::default());
        assert!((l.length - 5.0 * PI).abs() < 1e-12);
        let p = l.position(l.length / 2.0, 1.0);
        let (s, r) = l.local_coordinates(p);
        assert!((s - l.length / 2.0).abs() < 1e-9 && (r - 1.0).abs() < 1e-9, "{s} {r}");
        let h = l.heading_at(0.0);
        assert!((h - PI / 2.0).abs() < 1e-12);
        let ccw = Lane::circular([0.0, 0.0], 10.0, PI, 0.0, false, LaneOptions::default());
        assert!(ccw.length > 0.0);
    }

    #[test]
    fn sine_coordinates() {
        let l = Lane::sine([0.0, 0.0], [100.0, 0.0], 2.0, 0.1, 0.3, LaneOptions::default());
        let p = l.position(30.0, 0.5);
        let (s, r) = l.local_coordinates(p);
        assert!((s - 30.0).abs() < 1e-12 && (r - 0.5).abs() < 1e-12);
        assert!((l.heading_at(0.0) - (0.2f64 * 0.3f64.cos()).atan()).abs() < 1e-15);
    }
}
