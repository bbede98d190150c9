//! A short-term map of what the platform IR sensors have seen: each in-range reading becomes a
//! point in the odometry frame, so an obstacle stays known after it leaves the narrow beams
//! (when it is beside the chair, or when a Sharp reading folds back at contact and reads far).

use std::collections::VecDeque;

use super::odometry::Pose2;

/// How long the map remembers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapParams {
    /// Points older than this are forgotten (s): long enough for one approach, short enough
    /// that odometry drift stays at a few centimetres.
    pub memory_s: f64,
    /// Points farther than this from the chair are forgotten (m).
    pub forget_beyond_m: f64,
    /// At most this many points are kept (the oldest go first).
    pub max_points: usize,
}

impl Default for MapParams {
    fn default() -> Self {
        MapParams {
            memory_s: 60.0,
            forget_beyond_m: 3.0,
            max_points: 2000,
        }
    }
}

/// One mapped point.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MapPoint {
    /// Position in the odometry frame (m).
    xy_m: [f64; 2],
    /// When it was seen (s).
    t_s: f64,
}

/// The obstacle points, in the odometry frame.
#[derive(Debug, Clone, Default)]
pub struct ObstacleMap {
    params: MapParams,
    points: VecDeque<MapPoint>,
}

impl ObstacleMap {
    /// An empty map.
    pub fn new(params: MapParams) -> Self {
        ObstacleMap {
            params,
            points: VecDeque::new(),
        }
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// Number of points held.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when nothing is mapped.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Adds the point a sensor at `sensor_m` (base_link, m) with beam heading `heading_rad`
    /// (base_link) sees at `distance_m`, the chair being at `chair` (odometry frame), at time `t_s`.
    pub fn add(
        &mut self,
        t_s: f64,
        chair: &Pose2,
        sensor_m: [f64; 2],
        heading_rad: f64,
        distance_m: f64,
    ) {
        let (s, c) = heading_rad.sin_cos();
        let hit = [sensor_m[0] + distance_m * c, sensor_m[1] + distance_m * s];
        self.add_point(t_s, chair, hit);
    }

    /// Adds a point seen at `xy_m` (base_link, m), the chair being at `chair` (odometry frame),
    /// at time `t_s`.
    pub fn add_point(&mut self, t_s: f64, chair: &Pose2, xy_m: [f64; 2]) {
        self.points.push_back(MapPoint {
            xy_m: chair.to_parent(xy_m),
            t_s,
        });
        while self.points.len() > self.params.max_points {
            self.points.pop_front();
        }
    }

    /// Forgets points too old or too far at time `t_s` and returns the rest in the chair's
    /// frame (base_link, m).
    pub fn points_in_chair(&mut self, t_s: f64, chair: &Pose2) -> Vec<[f64; 2]> {
        let p = self.params;
        self.points.retain(|m| {
            let d = (m.xy_m[0] - chair.x_m).hypot(m.xy_m[1] - chair.y_m);
            t_s - m.t_s <= p.memory_s && d <= p.forget_beyond_m
        });
        self.points
            .iter()
            .map(|m| chair.from_parent(m.xy_m))
            .collect()
    }
}
