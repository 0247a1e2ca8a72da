//! The road network (`highway_env.road.road.RoadNetwork`): a graph of lanes between named
//! nodes. Names live only at the boundary; inside, nodes are `u16` ids and each lane has a flat
//! index, so lane lookups are array reads.

use crate::geom::V2;
use crate::lane::{Lane, LaneOptions, LineType, DEFAULT_WIDTH};
use std::collections::HashMap;

/// A node id (index into [`RoadNetwork::node_names`]).
pub type NodeId = u16;

/// `(from, to, id)` of a lane, with the lane's flat index in the network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LaneIndex {
    pub from: NodeId,
    pub to: NodeId,
    pub id: u16,
    pub flat: u32,
}

impl LaneIndex {
    /// Same `(from, to)` road.
    #[inline]
    pub fn same_road(&self, other: &LaneIndex) -> bool {
        self.from == other.from && self.to == other.to
    }
}

/// One step of a planned route: `(from, to, id or None)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct RouteEntry {
    pub from: NodeId,
    pub to: NodeId,
    pub id: Option<u16>,
}

impl From<LaneIndex> for RouteEntry {
    fn from(l: LaneIndex) -> Self {
        Self { from: l.from, to: l.to, id: Some(l.id) }
    }
}

/// The lane graph, iterated in Python dict order (nodes and edges by first insertion).
#[derive(Clone, Debug, Default)]
pub struct RoadNetwork {
    names: Vec<String>,
    lookup: HashMap<String, NodeId>,
    /// Per node: its outgoing roads `(to, flat lane indices)`, in insertion order.
    out: Vec<Vec<(NodeId, Vec<u32>)>>,
    /// The graph's keys (nodes with outgoing lanes), in insertion order.
    from_order: Vec<NodeId>,
    lanes: Vec<Lane>,
    indices: Vec<LaneIndex>,
    /// Flat lane indices in the graph's iteration order.
    order: Vec<u32>,
}

impl RoadNetwork {
    pub fn new() -> Self {
        Self::default()
    }

    fn intern(&mut self, name: &str) -> NodeId {
        if let Some(&id) = self.lookup.get(name) {
            return id;
        }
        let id = self.names.len() as NodeId;
        self.names.push(name.to_string());
        self.lookup.insert(name.to_string(), id);
        self.out.push(Vec::new());
        id
    }

    /// `add_lane(_from, _to, lane)`.
    pub fn add_lane(&mut self, from: &str, to: &str, lane: Lane) -> LaneIndex {
        let f = self.intern(from);
        let t = self.intern(to);
        if !self.from_order.contains(&f) {
            self.from_order.push(f);
        }
        let flat = self.lanes.len() as u32;
        let edges = &mut self.out[f as usize];
        let id = match edges.iter_mut().find(|(to, _)| *to == t) {
            Some((_, ls)) => {
                ls.push(flat);
                ls.len() - 1
            }
            None => {
                edges.push((t, vec![flat]));
                0
            }
        };
        let index = LaneIndex { from: f, to: t, id: id as u16, flat };
        self.lanes.push(lane);
        self.indices.push(index);
        self.order = self
            .from_order
            .iter()
            .flat_map(|&f| self.out[f as usize].iter().flat_map(|(_, ls)| ls.iter().copied()))
            .collect();
        index
    }

    /// `add_lane_bidirectional(_from, _to, lane)`: the lane under both edges.
    pub fn add_lane_bidirectional(&mut self, from: &str, to: &str, lane: Lane) {
        self.add_lane(from, to, lane.clone());
        self.add_lane(to, from, lane);
    }

    pub fn node_names(&self) -> &[String] {
        &self.names
    }
    pub fn node_name(&self, n: NodeId) -> &str {
        &self.names[n as usize]
    }
    pub fn node(&self, name: &str) -> Option<NodeId> {
        self.lookup.get(name).copied()
    }
    /// Number of lanes in the network.
    pub fn lane_count(&self) -> usize {
        self.lanes.len()
    }
    /// All lanes in flat order with their indices.
    pub fn lanes(&self) -> impl Iterator<Item = (LaneIndex, &Lane)> {
        self.indices.iter().copied().zip(self.lanes.iter())
    }

    /// The lanes of road `(from, to)` (flat indices), if the road exists.
    #[inline]
    pub fn road(&self, from: NodeId, to: NodeId) -> Option<&[u32]> {
        self.out.get(from as usize)?.iter().find(|(t, _)| *t == to).map(|(_, ls)| ls.as_slice())
    }

    /// Number of lanes on road `(from, to)` (0 if absent).
    #[inline]
    pub fn road_len(&self, from: NodeId, to: NodeId) -> usize {
        self.road(from, to).map_or(0, |r| r.len())
    }

    /// The roads leaving `node`, in insertion order (`graph[node].keys()`).
    pub fn next_roads(&self, node: NodeId) -> impl Iterator<Item = (NodeId, &[u32])> {
        self.out.get(node as usize).into_iter().flat_map(|v| v.iter().map(|(t, ls)| (*t, ls.as_slice())))
    }

    /// Whether `node` is a key of the graph (has outgoing lanes).
    pub fn has_outgoing(&self, node: NodeId) -> bool {
        self.out.get(node as usize).is_some_and(|v| !v.is_empty())
    }

    /// The graph's keys, in order.
    pub fn from_nodes(&self) -> &[NodeId] {
        &self.from_order
    }

    /// `(from, to, id)` as a [`LaneIndex`], if that lane exists.
    pub fn index(&self, from: NodeId, to: NodeId, id: usize) -> Option<LaneIndex> {
        self.road(from, to)?.get(id).map(|&flat| self.indices[flat as usize])
    }

    /// `(from, to, id)` by node names.
    pub fn index_by_name(&self, from: &str, to: &str, id: usize) -> Option<LaneIndex> {
        self.index(self.node(from)?, self.node(to)?, id)
    }

    /// `get_lane(index)`.
    #[inline]
    pub fn lane(&self, i: LaneIndex) -> &Lane {
        &self.lanes[i.flat as usize]
    }
    #[inline]
    pub fn lane_flat(&self, flat: u32) -> &Lane {
        &self.lanes[flat as usize]
    }
    #[inline]
    pub fn index_flat(&self, flat: u32) -> LaneIndex {
        self.indices[flat as usize]
    }

    /// `get_closest_lane_index(position, heading)`: the first lane of least
    /// `distance_with_heading`, in graph order.
    pub fn closest_lane_index(&self, p: V2, heading: f64) -> LaneIndex {
        let mut best = f64::INFINITY;
        let mut best_i = self.order[0];
        let mut first = true;
        for &flat in &self.order {
            let d = self.lanes[flat as usize].distance_with_heading(p, heading);
            // np.argmin: first minimum; a NaN is the minimum at its first occurrence
            if first || d < best || (d.is_nan() && !best.is_nan()) {
                best = d;
                best_i = flat;
                first = false;
            }
        }
        self.indices[best_i as usize]
    }

    /// `get_closest_lane_index(position, heading=None)`.
    pub fn closest_lane_index_no_heading(&self, p: V2) -> LaneIndex {
        let mut best = f64::INFINITY;
        let mut best_i = self.order[0];
        let mut first = true;
        for &flat in &self.order {
            let d = self.lanes[flat as usize].distance(p);
            if first || d < best || (d.is_nan() && !best.is_nan()) {
                best = d;
                best_i = flat;
                first = false;
            }
        }
        self.indices[best_i as usize]
    }

    /// `side_lanes(lane_index)`: the lanes left then right of it on its road.
    pub fn side_lanes(&self, l: LaneIndex) -> ([Option<LaneIndex>; 2], usize) {
        let mut out = [None, None];
        let mut n = 0;
        let len = self.road_len(l.from, l.to);
        if l.id > 0 {
            out[n] = self.index(l.from, l.to, l.id as usize - 1);
            n += 1;
        }
        if (l.id as usize) + 1 < len {
            out[n] = self.index(l.from, l.to, l.id as usize + 1);
            n += 1;
        }
        (out, n)
    }

    /// `next_lane(current_index, route, position)`. Pops the route's head when it is the
    /// current road, as highway-env does (the route list is the vehicle's own).
    pub fn next_lane(&self, current: LaneIndex, route: Option<&mut Vec<RouteEntry>>, position: V2) -> LaneIndex {
        let (from, to, id) = (current.from, current.to, current.id);
        let mut next_to: Option<NodeId> = None;
        let mut next_id: Option<u16> = None;
        if let Some(route) = route {
            if !route.is_empty() {
                if route[0].from == from && route[0].to == to {
                    route.remove(0);
                }
                if !route.is_empty() && route[0].from == to {
                    next_to = Some(route[0].to);
                    next_id = route[0].id;
                }
            }
        }
        let lane = self.lane(current);
        let (long, _lat) = lane.local_coordinates(position);
        let projected = lane.position(long, 0.0);
        match next_to {
            None => {
                if !self.has_outgoing(to) {
                    return current;
                }
                let mut best: Option<(NodeId, u16, f64)> = None;
                for (nt, _) in self.next_roads(to) {
                    let (nid, d) = self.next_lane_given_next_road(from, to, id, nt, next_id, projected);
                    if best.is_none_or(|(_, _, bd)| d < bd) {
                        best = Some((nt, nid, d));
                    }
                }
                match best {
                    Some((nt, nid, _)) => self.index(to, nt, nid as usize).unwrap_or(current),
                    None => current,
                }
            }
            Some(nt) => {
                let (nid, _) = self.next_lane_given_next_road(from, to, id, nt, next_id, projected);
                self.index(to, nt, nid as usize).unwrap_or(current)
            }
        }
    }

    /// `next_lane_given_next_road`.
    pub fn next_lane_given_next_road(
        &self,
        from: NodeId,
        to: NodeId,
        id: u16,
        next_to: NodeId,
        next_id: Option<u16>,
        position: V2,
    ) -> (u16, f64) {
        let next_road = self.road(to, next_to).unwrap_or(&[]);
        let nid = if self.road_len(from, to) == next_road.len() {
            next_id.unwrap_or(id)
        } else {
            let mut best = 0u16;
            let mut best_d = f64::INFINITY;
            for (l, &flat) in next_road.iter().enumerate() {
                let d = self.lanes[flat as usize].distance(position);
                if l == 0 || d < best_d {
                    best = l as u16;
                    best_d = d;
                }
            }
            best
        };
        let d = match next_road.get(nid as usize) {
            Some(&flat) => self.lanes[flat as usize].distance(position),
            None => f64::NAN,
        };
        (nid, d)
    }

    /// `shortest_path(start, goal)`: breadth-first, successors in sorted name order.
    pub fn shortest_path(&self, start: NodeId, goal: NodeId) -> Vec<NodeId> {
        if !self.has_outgoing(start) {
            return Vec::new();
        }
        let mut queue: std::collections::VecDeque<(NodeId, Vec<NodeId>)> = std::collections::VecDeque::new();
        queue.push_back((start, vec![start]));
        while let Some((node, path)) = queue.pop_front() {
            if !self.has_outgoing(node) {
                return Vec::new();
            }
            let mut nexts: Vec<NodeId> = self.next_roads(node).map(|(t, _)| t).filter(|t| !path.contains(t)).collect();
            nexts.sort_by(|a, b| self.names[*a as usize].cmp(&self.names[*b as usize]));
            for n in nexts {
                if n == goal {
                    let mut p = path.clone();
                    p.push(n);
                    return p;
                } else if self.has_outgoing(n) {
                    let mut p = path.clone();
                    p.push(n);
                    queue.push_back((n, p));
                }
            }
        }
        Vec::new()
    }

    /// `is_same_road(l1, l2, same_lane)`.
    pub fn is_same_road(l1: RouteEntry, l2: RouteEntry, same_lane: bool) -> bool {
        l1.from == l2.from && l1.to == l2.to && (!same_lane || l1.id == l2.id)
    }

    /// `is_leading_to_road(l1, l2, same_lane)`.
    pub fn is_leading_to_road(l1: RouteEntry, l2: RouteEntry, same_lane: bool) -> bool {
        l1.to == l2.from && (!same_lane || l1.id == l2.id)
    }

    /// `is_connected_road(l1, l2, route, same_lane, depth)`.
    pub fn is_connected_road(&self, l1: RouteEntry, l2: RouteEntry, route: Option<&[RouteEntry]>, same_lane: bool, depth: i32) -> bool {
        if Self::is_same_road(l2, l1, same_lane) || Self::is_leading_to_road(l2, l1, same_lane) {
            return true;
        }
        if depth > 0 {
            let route = route.filter(|r| !r.is_empty());
            if let Some(r) = route {
                if r[0].from == l1.from && r[0].to == l1.to {
                    return self.is_connected_road(l1, l2, Some(&r[1..]), same_lane, depth);
                } else if r[0].from == l1.to {
                    return self.is_connected_road(r[0], l2, Some(&r[1..]), same_lane, depth - 1);
                }
            }
            let to = l1.to;
            // `any([...])` evaluates every branch; the result is the same as short-circuiting
            return self
                .next_roads(to)
                .map(|(t, _)| t)
                .collect::<Vec<_>>()
                .into_iter()
                .any(|l1_to| self.is_connected_road(RouteEntry { from: to, to: l1_to, id: l1.id }, l2, route, same_lane, depth - 1));
        }
        false
    }

    /// `RoadNetwork.straight_road_network(lanes, start, length, angle, speed_limit, nodes_str, net)`.
    pub fn straight_road_network(
        lanes: usize,
        start: f64,
        length: f64,
        angle: f64,
        speed_limit: f64,
        nodes: (&str, &str),
        net: Option<RoadNetwork>,
    ) -> RoadNetwork {
        let mut net = net.unwrap_or_default();
        let (c, s) = (angle.cos(), angle.sin());
        for lane in 0..lanes {
            let origin = [start, lane as f64 * DEFAULT_WIDTH];
            let end = [start + length, lane as f64 * DEFAULT_WIDTH];
            // rotation @ v with rotation = [[c, s], [-s, c]]
            let rot = |v: V2| -> V2 { [s.mul_add(v[1], c * v[0]), c.mul_add(v[1], -s * v[0])] };
            let line_types = [
                if lane == 0 { LineType::ContinuousLine } else { LineType::Striped },
                if lane + 1 == lanes { LineType::ContinuousLine } else { LineType::None },
            ];
            net.add_lane(
                nodes.0,
                nodes.1,
                Lane::straight(rot(origin), rot(end), LaneOptions { line_types, speed_limit, ..LaneOptions::default() }),
            );
        }
        net
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_network_lookup() {
        let net = RoadNetwork::straight_road_network(3, 0.0, 10000.0, 0.0, 30.0, ("0", "1"), None);
        assert_eq!(net.lane_count(), 3);
        let l1 = net.index_by_name("0", "1", 1).unwrap_or_else(|| unreachable!());
        assert_eq!(net.lane(l1).local_coordinates([50.0, 4.5]), (50.0, 0.5));
        assert_eq!(net.closest_lane_index([50.0, 9.0], 0.0).id, 2);
        assert_eq!(net.closest_lane_index([50.0, 5.9], 0.0).id, 1);
        let (side, n) = net.side_lanes(l1);
        assert_eq!(n, 2);
        assert_eq!(side[0].map(|l| l.id), Some(0));
        assert_eq!(side[1].map(|l| l.id), Some(2));
        // no road leaves "1": next_lane keeps the lane
        assert_eq!(net.next_lane(l1, None, [9999.0, 4.0]), l1);
    }

    #[test]
    fn graph_order_and_paths() {
        let mut net = RoadNetwork::new();
        let o = LaneOptions::default();
        net.add_lane("a", "b", Lane::straight([0.0, 0.0], [10.0, 0.0], o.clone()));
        net.add_lane("b", "c", Lane::straight([10.0, 0.0], [20.0, 0.0], o.clone()));
        net.add_lane("b", "d", Lane::straight([10.0, 0.0], [10.0, 10.0], o.clone()));
        net.add_lane("a", "b", Lane::straight([0.0, 4.0], [10.0, 4.0], o.clone()));
        net.add_lane("d", "c", Lane::straight([10.0, 10.0], [20.0, 0.0], o));
        let (a, c, d) = (net.node("a").unwrap_or(0), net.node("c").unwrap_or(0), net.node("d").unwrap_or(0));
        let b = net.node("b").unwrap_or(0);
        assert_eq!(net.shortest_path(a, c), vec![a, b, c]);
        assert_eq!(net.shortest_path(c, a), Vec::<NodeId>::new());
        assert_eq!(net.road_len(a, b), 2);
        // next lane from a->b lane 1 at the end: b->c (1 lane) and b->d; the closest to the projection
        let ab1 = net.index(a, b, 1).unwrap_or_else(|| unreachable!());
        let nl = net.next_lane(ab1, None, [10.0, 4.0]);
        assert_eq!((nl.from, nl.to), (b, d));
        let mut route = vec![RouteEntry { from: a, to: b, id: None }, RouteEntry { from: b, to: c, id: None }];
        let nl = net.next_lane(ab1, Some(&mut route), [10.0, 4.0]);
        assert_eq!((nl.from, nl.to, nl.id), (b, c, 0));
        assert_eq!(route.len(), 1);
        assert!(net.is_connected_road(
            RouteEntry { from: a, to: b, id: Some(0) },
            RouteEntry { from: d, to: c, id: Some(0) },
            None,
            false,
            2
        ));
    }
}
