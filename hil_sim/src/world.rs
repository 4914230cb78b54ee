//! The simulated terrain: a raster obstacle map in the mission's ENU frame.
//!
//! Built from the mission graph and one weather. Everything off the road network
//! is impassable; every edge is a drivable corridor; a *blocked* edge has a
//! physical barrier across its corridor within the first 20 m from each end, so
//! the firmware's sense test discovers it the way a real robot would (from LIDAR),
//! never from a flag it could read. Scenario extras add obstacles (which may
//! cover a node's exact coordinate) and slow terrain.

use base_core::graph::Graph;

/// Raster resolution, metres per cell.
pub const WORLD_RES_M: f64 = 0.2;
/// Free margin around the graph's bounding box, metres.
pub const WORLD_MARGIN_M: f64 = 40.0;

/// Geometry of the road network as painted into the raster.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldConfig {
    /// Full width of an edge corridor, metres.
    pub corridor_width_m: f64,
    /// Radius of the free disc around each node, metres.
    pub node_clearing_m: f64,
    /// Distance of a blocked edge's barrier from each end, metres (< the 20 m sense distance).
    pub barrier_offset_m: f64,
    /// Barrier thickness along the edge, metres.
    pub barrier_thickness_m: f64,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            corridor_width_m: 7.0,
            node_clearing_m: 7.0,
            barrier_offset_m: 9.0,
            barrier_thickness_m: 1.2,
        }
    }
}

/// A scenario obstacle.
#[derive(Clone, Debug, PartialEq)]
pub enum Obstacle {
    /// A disc (a bush, a boulder) at ENU `(x, y)` with radius `r`.
    Disc { x: f64, y: f64, r: f64 },
    /// An axis-aligned box (a parked car) from `(x0, y0)` to `(x1, y1)`.
    Rect { x0: f64, y0: f64, x1: f64, y1: f64 },
}

/// A region of slow terrain: vehicles there reach only `speed_factor` of their commanded speed.
#[derive(Clone, Debug, PartialEq)]
pub struct SlowZone {
    pub x: f64,
    pub y: f64,
    pub r: f64,
    pub speed_factor: f64,
}

/// The barrier painted across a blocked edge's corridor: the capsule of
/// `thickness_m` around the segment `a`–`b`.
#[derive(Clone, Debug, PartialEq)]
pub struct Barrier {
    /// Index of the blocked edge.
    pub edge: usize,
    pub a: (f64, f64),
    pub b: (f64, f64),
    pub thickness_m: f64,
}

/// The terrain raster, and the shapes it was painted from (for plots).
#[derive(Clone, Debug)]
pub struct World {
    pub origin: (f64, f64),
    pub width: usize,
    pub height: usize,
    /// `true` = impassable (and a LIDAR return).
    blocked: Vec<bool>,
    /// Per free cell, how many rings of cells round it are free and inside the raster
    /// (Chebyshev clearance, capped at 255; 0 for a blocked cell): a ray that stands
    /// in such a cell can take that many steps less one without looking (`ray_cast`).
    clearance: Vec<u8>,
    slow: Vec<SlowZone>,
    config: WorldConfig,
    barriers: Vec<Barrier>,
    obstacles: Vec<Obstacle>,
}

impl World {
    /// Paints the road network of `graph` for the weather `edge_blocked` (one flag per edge).
    pub fn build(
        graph: &Graph,
        edge_blocked: &[bool],
        cfg: &WorldConfig,
        obstacles: &[Obstacle],
        slow: &[SlowZone],
    ) -> World {
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for n in &graph.nodes {
            x0 = x0.min(n.enu.0);
            y0 = y0.min(n.enu.1);
            x1 = x1.max(n.enu.0);
            y1 = y1.max(n.enu.1);
        }
        for e in &graph.edges {
            for p in &e.polyline {
                x0 = x0.min(p.0);
                y0 = y0.min(p.1);
                x1 = x1.max(p.0);
                y1 = y1.max(p.1);
            }
        }
        if graph.nodes.is_empty() {
            (x0, y0, x1, y1) = (0.0, 0.0, 0.0, 0.0);
        }
        let origin = (x0 - WORLD_MARGIN_M, y0 - WORLD_MARGIN_M);
        let width = ((x1 - x0 + 2.0 * WORLD_MARGIN_M) / WORLD_RES_M).ceil() as usize + 1;
        let height = ((y1 - y0 + 2.0 * WORLD_MARGIN_M) / WORLD_RES_M).ceil() as usize + 1;
        let mut w = World {
            origin,
            width,
            height,
            blocked: vec![true; width * height],
            clearance: Vec::new(),
            slow: slow.to_vec(),
            config: cfg.clone(),
            barriers: Vec::new(),
            obstacles: obstacles.to_vec(),
        };
        let half = cfg.corridor_width_m / 2.0;
        for e in &graph.edges {
            for seg in e.polyline.windows(2) {
                w.paint_capsule(seg[0], seg[1], half, false);
            }
        }
        for n in &graph.nodes {
            w.paint_capsule(n.enu, n.enu, cfg.node_clearing_m, false);
        }
        for (ei, (e, _)) in graph
            .edges
            .iter()
            .zip(edge_blocked)
            .enumerate()
            .filter(|(_, (_, blocked))| **blocked)
        {
            for from_end in [false, true] {
                let (p, dir) = point_along(&e.polyline, cfg.barrier_offset_m, from_end);
                let normal = (-dir.1, dir.0);
                let reach = half + 1.0;
                let a = (p.0 - normal.0 * reach, p.1 - normal.1 * reach);
                let b = (p.0 + normal.0 * reach, p.1 + normal.1 * reach);
                w.paint_capsule(a, b, cfg.barrier_thickness_m / 2.0, true);
                w.barriers.push(Barrier {
                    edge: ei,
                    a,
                    b,
                    thickness_m: cfg.barrier_thickness_m,
                });
            }
        }
        for o in obstacles {
            match *o {
                Obstacle::Disc { x, y, r } => w.paint_capsule((x, y), (x, y), r, true),
                Obstacle::Rect { x0, y0, x1, y1 } => w.paint_rect(x0, y0, x1, y1, true),
            }
        }
        w.clearance = clearance(&w.blocked, w.width, w.height);
        w
    }

    /// The road geometry the raster was painted with.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// The barriers across the blocked edges' corridors.
    pub fn barriers(&self) -> &[Barrier] {
        &self.barriers
    }

    /// The scenario's obstacles, resolved to ENU shapes.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The regions of slow terrain.
    pub fn slow_zones(&self) -> &[SlowZone] {
        &self.slow
    }

    /// The raster index of the cell holding `(x, y)`. `⌊f⌋ ≥ 0` exactly when `f ≥ 0`,
    /// and there `f as usize` is `⌊f⌋` (saturating beyond): no `floor` call, which the
    /// baseline x86-64 target makes a libm function (it was 5% of a demo's time).
    #[inline]
    fn cell(&self, x: f64, y: f64) -> Option<usize> {
        let fx = (x - self.origin.0) / WORLD_RES_M;
        let fy = (y - self.origin.1) / WORLD_RES_M;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (cx, cy) = (fx as usize, fy as usize);
        if cx >= self.width || cy >= self.height {
            return None;
        }
        Some(cy * self.width + cx)
    }

    /// Whether the point is impassable (outside the raster counts as impassable).
    pub fn is_blocked(&self, x: f64, y: f64) -> bool {
        self.cell(x, y).is_none_or(|i| self.blocked[i])
    }

    /// The terrain speed factor at a point (1 = normal ground).
    pub fn speed_factor(&self, x: f64, y: f64) -> f64 {
        self.slow
            .iter()
            .filter(|z| (x - z.x).hypot(y - z.y) <= z.r)
            .map(|z| z.speed_factor)
            .fold(1.0, f64::min)
    }

    /// Distance from `(x, y)` along heading `theta` to the first impassable cell, up to `max_range`.
    ///
    /// The ray marches in steps of one cell length and returns at the first point in an
    /// impassable cell. The points are the same as a plain march's (the same running
    /// sums), but where the raster says the next `r` rings of cells are free the ray
    /// takes `r − 1` steps without looking: a step moves at most one cell length, so
    /// those points stay within the rings (one ring spare for the rounding of the sums).
    pub fn ray_cast(&self, x: f64, y: f64, theta: f64, max_range: f64) -> Option<f64> {
        let step = WORLD_RES_M;
        let (dx, dy) = (theta.cos() * step, theta.sin() * step);
        let steps = (max_range / step) as usize;
        let (mut px, mut py) = (x, y);
        let mut i = 1;
        while i <= steps {
            px += dx;
            py += dy;
            let Some(cell) = self.cell(px, py) else {
                return Some(i as f64 * step);
            };
            if self.blocked[cell] {
                return Some(i as f64 * step);
            }
            let skip = usize::from(self.clearance[cell].saturating_sub(1)).min(steps - i);
            for _ in 0..skip {
                px += dx;
                py += dy;
            }
            i += skip + 1;
        }
        None
    }

    fn paint_capsule(&mut self, a: (f64, f64), b: (f64, f64), r: f64, value: bool) {
        let (lo_x, hi_x) = (a.0.min(b.0) - r, a.0.max(b.0) + r);
        let (lo_y, hi_y) = (a.1.min(b.1) - r, a.1.max(b.1) + r);
        self.for_cells(
            lo_x,
            lo_y,
            hi_x,
            hi_y,
            |x, y| dist_to_segment((x, y), a, b) <= r,
            value,
        );
    }

    fn paint_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, value: bool) {
        self.for_cells(
            x0.min(x1),
            y0.min(y1),
            x0.max(x1),
            y0.max(y1),
            |_, _| true,
            value,
        );
    }

    fn for_cells(
        &mut self,
        lo_x: f64,
        lo_y: f64,
        hi_x: f64,
        hi_y: f64,
        inside: impl Fn(f64, f64) -> bool,
        value: bool,
    ) {
        let to_cell = |v: f64, o: f64, max: usize| {
            (((v - o) / WORLD_RES_M).floor().max(0.0) as usize).min(max.saturating_sub(1))
        };
        let (cx0, cx1) = (
            to_cell(lo_x, self.origin.0, self.width),
            to_cell(hi_x, self.origin.0, self.width),
        );
        let (cy0, cy1) = (
            to_cell(lo_y, self.origin.1, self.height),
            to_cell(hi_y, self.origin.1, self.height),
        );
        for cy in cy0..=cy1 {
            for cx in cx0..=cx1 {
                let x = self.origin.0 + (cx as f64 + 0.5) * WORLD_RES_M;
                let y = self.origin.1 + (cy as f64 + 0.5) * WORLD_RES_M;
                if inside(x, y) {
                    self.blocked[cy * self.width + cx] = value;
                }
            }
        }
    }
}

/// Chebyshev clearance of every cell (see `World::clearance`): two chamfer passes give
/// each free cell its distance in cells to the nearest blocked one; the rings that fit
/// are one fewer, and no more than reach the raster's edge.
fn clearance(blocked: &[bool], width: usize, height: usize) -> Vec<u8> {
    let mut d: Vec<u16> = blocked
        .iter()
        .map(|&b| if b { 0 } else { u16::MAX })
        .collect();
    let at = |cx: usize, cy: usize| cy * width + cx;
    for cy in 0..height {
        for cx in 0..width {
            let mut v = d[at(cx, cy)];
            if cx > 0 {
                v = v.min(d[at(cx - 1, cy)].saturating_add(1));
            }
            if cy > 0 {
                for nx in cx.saturating_sub(1)..=(cx + 1).min(width - 1) {
                    v = v.min(d[at(nx, cy - 1)].saturating_add(1));
                }
            }
            d[at(cx, cy)] = v;
        }
    }
    for cy in (0..height).rev() {
        for cx in (0..width).rev() {
            let mut v = d[at(cx, cy)];
            if cx + 1 < width {
                v = v.min(d[at(cx + 1, cy)].saturating_add(1));
            }
            if cy + 1 < height {
                for nx in cx.saturating_sub(1)..=(cx + 1).min(width - 1) {
                    v = v.min(d[at(nx, cy + 1)].saturating_add(1));
                }
            }
            d[at(cx, cy)] = v;
        }
    }
    let mut out = vec![0u8; width * height];
    for cy in 0..height {
        for cx in 0..width {
            let i = at(cx, cy);
            if blocked[i] {
                continue;
            }
            let edge = cx.min(cy).min(width - 1 - cx).min(height - 1 - cy);
            let rings = usize::from(d[i].saturating_sub(1)).min(edge).min(255);
            out[i] = rings as u8;
        }
    }
    out
}

fn dist_to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (vx, vy) = (b.0 - a.0, b.1 - a.1);
    let len2 = vx * vx + vy * vy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * vx + (p.1 - a.1) * vy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - t * vx).hypot(p.1 - a.1 - t * vy)
}

/// The point `dist` metres along a polyline (from its start, or from its end if
/// `from_end`), and the unit direction of travel there.
pub fn point_along(poly: &[(f64, f64)], dist: f64, from_end: bool) -> ((f64, f64), (f64, f64)) {
    let pts: Vec<(f64, f64)> = if from_end {
        poly.iter().rev().copied().collect()
    } else {
        poly.to_vec()
    };
    let mut left = dist;
    let mut last_dir = (1.0, 0.0);
    for seg in pts.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        let len = (b.0 - a.0).hypot(b.1 - a.1);
        if len <= 0.0 {
            continue;
        }
        last_dir = ((b.0 - a.0) / len, (b.1 - a.1) / len);
        if left <= len {
            return ((a.0 + last_dir.0 * left, a.1 + last_dir.1 * left), last_dir);
        }
        left -= len;
    }
    (pts.last().copied().unwrap_or((0.0, 0.0)), last_dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_graph() -> Graph {
        crate::testkit::line_graph(&[("A", 0.0), ("B", 60.0), ("C", 120.0)], 0.5)
    }

    #[test]
    fn corridors_are_free_and_the_rest_is_not() {
        let w = World::build(
            &line_graph(),
            &[false, false],
            &WorldConfig::default(),
            &[],
            &[],
        );
        assert!(!w.is_blocked(30.0, 0.0));
        assert!(!w.is_blocked(30.0, 3.0));
        assert!(w.is_blocked(30.0, 10.0));
        assert!(w.is_blocked(-1e6, 0.0), "outside the raster is impassable");
    }

    #[test]
    fn a_blocked_edge_has_a_barrier_near_each_end_only() {
        let cfg = WorldConfig::default();
        let w = World::build(&line_graph(), &[false, true], &cfg, &[], &[]);
        // Barriers at 9 m from B (x = 69) and 9 m from C (x = 111), across the corridor.
        assert!(w.is_blocked(60.0 + cfg.barrier_offset_m, 0.0));
        assert!(w.is_blocked(120.0 - cfg.barrier_offset_m, 2.5));
        assert!(
            !w.is_blocked(90.0, 0.0),
            "the middle of the corridor is open"
        );
        assert!(!w.is_blocked(30.0, 0.0), "the open edge has no barrier");
        let mids: Vec<(usize, f64)> = w
            .barriers()
            .iter()
            .map(|b| (b.edge, (b.a.0 + b.b.0) / 2.0))
            .collect();
        assert_eq!(
            mids,
            [
                (1, 60.0 + cfg.barrier_offset_m),
                (1, 120.0 - cfg.barrier_offset_m)
            ],
            "the barriers are kept for plots"
        );
        // A LIDAR beam from B along the edge hits the barrier at about 9 m.
        let hit = w.ray_cast(60.0, 0.0, 0.0, 30.0).expect("barrier seen");
        assert!(
            (hit - (cfg.barrier_offset_m - cfg.barrier_thickness_m / 2.0)).abs() < 0.3,
            "{hit}"
        );
    }

    /// The plain march `ray_cast` skips steps of (the implementation before the
    /// clearance raster, floor and all).
    fn ray_cast_reference(w: &World, x: f64, y: f64, theta: f64, max_range: f64) -> Option<f64> {
        let blocked = |x: f64, y: f64| {
            let cx = ((x - w.origin.0) / WORLD_RES_M).floor();
            let cy = ((y - w.origin.1) / WORLD_RES_M).floor();
            if !(cx >= 0.0 && cy >= 0.0) || cx as usize >= w.width || cy as usize >= w.height {
                return true;
            }
            w.blocked[cy as usize * w.width + cx as usize]
        };
        let step = WORLD_RES_M;
        let (dx, dy) = (theta.cos() * step, theta.sin() * step);
        let steps = (max_range / step) as usize;
        let (mut px, mut py) = (x, y);
        for i in 1..=steps {
            px += dx;
            py += dy;
            if blocked(px, py) {
                return Some(i as f64 * step);
            }
        }
        None
    }

    #[test]
    fn ray_cast_equals_the_plain_march() {
        let g = crate::testkit::line_graph(&[("A", 0.0), ("B", 60.0), ("C", 120.0)], 0.5);
        let obstacles = [
            Obstacle::Disc {
                x: 30.0,
                y: 1.0,
                r: 0.7,
            },
            Obstacle::Rect {
                x0: 80.0,
                y0: -2.0,
                x1: 81.0,
                y1: -0.5,
            },
        ];
        let w = World::build(&g, &[false, true], &WorldConfig::default(), &obstacles, &[]);
        let mut s = 0x1234_5678_u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..20_000 {
            let (x, y) = (-45.0 + 210.0 * rnd(), -12.0 + 24.0 * rnd());
            let theta = std::f64::consts::TAU * rnd();
            let range = 60.0 * rnd();
            let a = w.ray_cast(x, y, theta, range);
            assert_eq!(
                a,
                ray_cast_reference(&w, x, y, theta, range),
                "({x}, {y}) θ {theta}, {range} m"
            );
            if a.is_some() { hits += 1 } else { misses += 1 }
        }
        assert!(hits > 1000 && misses > 200, "{hits} hits, {misses} misses");
    }

    #[test]
    fn obstacles_and_slow_zones_apply() {
        let w = World::build(
            &line_graph(),
            &[false, false],
            &WorldConfig::default(),
            &[Obstacle::Disc {
                x: 60.0,
                y: 0.0,
                r: 1.0,
            }],
            &[SlowZone {
                x: 30.0,
                y: 0.0,
                r: 5.0,
                speed_factor: 0.5,
            }],
        );
        assert!(w.is_blocked(60.0, 0.0));
        assert!(!w.is_blocked(62.0, 0.0));
        assert_eq!(w.speed_factor(30.0, 1.0), 0.5);
        assert_eq!(w.speed_factor(0.0, 0.0), 1.0);
    }
}
