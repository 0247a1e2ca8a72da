//! Scene-building helpers shared by the scenarios (`Vehicle.create_random`, `near_split`), drawing
//! from the env's generator in highway-env's order.

use crate::geom::V2;
use crate::network::{LaneIndex, NodeId};
use crate::road::Road;
use crate::rng::Generator;

/// `utils.near_split(x, num_bins)`.
pub fn near_split(x: usize, num_bins: usize) -> Vec<usize> {
    let (q, r) = (x / num_bins, x % num_bins);
    let mut out = vec![q + 1; r];
    out.extend(std::iter::repeat_n(q, num_bins - r));
    out
}

/// The `(position, heading, speed)` that `Vehicle.create_random(road, speed, lane_from, lane_to,
/// lane_id, spacing)` gives, and the lane it picked. Draws: the road (`choice` of the graph's
/// keys, then of their roads; no draw for a single choice), the lane id (`choice(n)`, unless
/// given), the speed (`uniform(0.7 v_lim, 0.8 v_lim)`, unless given), the offset
/// (`uniform(0.9, 1.1)`).
pub fn create_random(
    road: &Road,
    rng: &mut Generator,
    speed: Option<f64>,
    lane_from: Option<NodeId>,
    lane_to: Option<NodeId>,
    lane_id: Option<usize>,
    spacing: f64,
) -> (V2, f64, f64, LaneIndex) {
    let net = &*road.network;
    let from = match lane_from {
        Some(f) => f,
        None => {
            let keys = net.from_nodes();
            keys[rng.choice_index(keys.len())]
        }
    };
    let to = match lane_to {
        Some(t) => t,
        None => {
            let tos: Vec<NodeId> = net.next_roads(from).map(|(t, _)| t).collect();
            tos[rng.choice_index(tos.len())]
        }
    };
    let n_lanes = net.road_len(from, to);
    let id = match lane_id {
        Some(i) => i,
        None => rng.choice_index(n_lanes),
    };
    let li = net.index(from, to, id).unwrap_or_else(|| net.index_flat(0));
    let lane = net.lane(li);
    let speed = match speed {
        Some(s) => s,
        None => rng.uniform(0.7 * lane.speed_limit, 0.8 * lane.speed_limit),
    };
    let default_spacing = 12.0 + 1.0 * speed;
    let offset = spacing * default_spacing * (-5.0 / 40.0 * n_lanes as f64).exp();
    let mut x0 = if road.vehicles.is_empty() {
        3.0 * offset
    } else {
        let mut m = f64::NEG_INFINITY;
        let mut first = true;
        for v in &road.vehicles {
            let s = lane.local_coordinates(v.position).0;
            // np.max: NaN propagates
            if first || s > m || s.is_nan() {
                if !m.is_nan() || first {
                    m = s;
                }
                first = false;
            }
        }
        m
    };
    x0 += offset * rng.uniform(0.9, 1.1);
    (lane.position(x0, 0.0), lane.heading_at(x0), speed, li)
}
