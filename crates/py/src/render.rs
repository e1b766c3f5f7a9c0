//! `render_mode="rgb_array"` frames, drawn natively: a small rasteriser of convex
//! polygons into an `(H, W, 3)` `uint8` image of an env's [`Scene`] (lanes as thick
//! polylines of the network's geometry, the pheromone field per zone, active
//! blockages, every running vehicle as a rotated rectangle coloured by who drives it).
//!
//! The world-to-pixel map fits the scene's bounds into the frame with one scale for
//! both axes, except that a long flat scene (a straight highway) may be stretched
//! across the road by up to [`MAX_STRETCH`] so that its lanes stay visible.

use pherl_env::scene::{LANE_WIDTH, Scene, VehiclePose};
use pherl_env::{Control, ScenarioEnv};

/// How much wider than to scale lanes may be drawn across a long, flat scene.
pub const MAX_STRETCH: f64 = 10.0;
/// Drawn vehicle length and width (m); the pose is the front bumper's.
const CAR_LENGTH: f64 = 5.0;
const CAR_WIDTH: f64 = 1.8;

/// Background, lane, blockage colours.
pub const BACKGROUND: [u8; 3] = [34, 68, 34];
pub const LANE: [u8; 3] = [96, 96, 96];
pub const BLOCKAGE: [u8; 3] = [20, 20, 20];
/// Vehicle colours: the ego, another agent, a vehicle of the built-in models.
pub const EGO: [u8; 3] = [255, 170, 0];
pub const AGENT: [u8; 3] = [40, 110, 255];
pub const BUILTIN: [u8; 3] = [235, 235, 235];

/// A frame being drawn: `h` rows of `w` RGB pixels and the world-to-pixel map.
pub struct Canvas {
    pub w: usize,
    pub h: usize,
    pub px: Vec<u8>,
    /// pixel = (x * sx + ox, y * sy + oy), y flipped (world y up, rows down).
    sx: f64,
    sy: f64,
    ox: f64,
    oy: f64,
}

impl Canvas {
    /// A `w` × `h` canvas fitting world bounds `[x0, y0, x1, y1]`.
    pub fn fit(w: usize, h: usize, bounds: [f64; 4]) -> Canvas {
        let (bw, bh) = (
            (bounds[2] - bounds[0]).max(1e-6),
            (bounds[3] - bounds[1]).max(1e-6),
        );
        let s = (w as f64 / bw).min(h as f64 / bh);
        let sx = s;
        let sy = (h as f64 / bh).min(s * MAX_STRETCH).max(s);
        let ox = (w as f64 - bw * sx) / 2.0 - bounds[0] * sx;
        let oy = (h as f64 - bh * sy) / 2.0 + bounds[3] * sy;
        let mut px = Vec::with_capacity(w * h * 3);
        for _ in 0..w * h {
            px.extend_from_slice(&BACKGROUND);
        }
        Canvas {
            w,
            h,
            px,
            sx,
            sy: -sy,
            ox,
            oy,
        }
    }

    /// The pixel coordinates (column, row; continuous) of world point `(x, y)`.
    pub fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        (x * self.sx + self.ox, y * self.sy + self.oy)
    }

    /// Fills the convex polygon of world points `pts` with `rgb` blended at `alpha`
    /// (1: opaque): every pixel whose centre lies inside.
    pub fn fill(&mut self, pts: &[[f64; 2]], rgb: [u8; 3], alpha: f32) {
        let p: Vec<(f64, f64)> = pts.iter().map(|q| self.to_px(q[0], q[1])).collect();
        let (mut r0, mut r1) = (f64::MAX, f64::MIN);
        for &(_, y) in &p {
            r0 = r0.min(y);
            r1 = r1.max(y);
        }
        if !(r0.is_finite() && r1.is_finite()) {
            return;
        }
        let row0 = (r0 - 0.5).ceil().max(0.0) as usize;
        let row1 = ((r1 - 0.5).floor()).min(self.h as f64 - 1.0);
        if row1 < 0.0 {
            return;
        }
        for row in row0..=row1 as usize {
            let yc = row as f64 + 0.5;
            let (mut c0, mut c1) = (f64::MAX, f64::MIN);
            for i in 0..p.len() {
                let (a, b) = (p[i], p[(i + 1) % p.len()]);
                if (a.1 <= yc && b.1 >= yc) || (b.1 <= yc && a.1 >= yc) {
                    let x = if (b.1 - a.1).abs() < 1e-12 {
                        c0 = c0.min(a.0.min(b.0));
                        c1 = c1.max(a.0.max(b.0));
                        continue;
                    } else {
                        a.0 + (yc - a.1) * (b.0 - a.0) / (b.1 - a.1)
                    };
                    c0 = c0.min(x);
                    c1 = c1.max(x);
                }
            }
            if c0 > c1 {
                continue;
            }
            let col0 = (c0 - 0.5).ceil().max(0.0) as usize;
            let col1 = (c1 - 0.5).floor().min(self.w as f64 - 1.0);
            if col1 < 0.0 {
                continue;
            }
            for col in col0..=col1 as usize {
                let i = (row * self.w + col) * 3;
                for (k, &c) in rgb.iter().enumerate() {
                    let old = f32::from(self.px[i + k]);
                    self.px[i + k] = (old + (f32::from(c) - old) * alpha).round() as u8;
                }
            }
        }
    }

    /// A polyline `width` m wide (one quad per segment, squared ends).
    pub fn polyline(&mut self, shape: &[[f64; 2]], width: f64, rgb: [u8; 3], alpha: f32) {
        let half = width / 2.0;
        for s in shape.windows(2) {
            let (dx, dy) = (s[1][0] - s[0][0], s[1][1] - s[0][1]);
            let len = dx.hypot(dy);
            if len < 1e-9 {
                continue;
            }
            let (nx, ny) = (-dy / len * half, dx / len * half);
            self.fill(
                &[
                    [s[0][0] + nx, s[0][1] + ny],
                    [s[1][0] + nx, s[1][1] + ny],
                    [s[1][0] - nx, s[1][1] - ny],
                    [s[0][0] - nx, s[0][1] - ny],
                ],
                rgb,
                alpha,
            );
        }
    }
}

/// The pheromone colour of value `v` in [-1, 1]: blue at -1, white at 0, red at +1 (the
/// viewer's).
pub fn field_colour(v: f32) -> [u8; 3] {
    let v = v.clamp(-1.0, 1.0);
    let t = |x: f32| (255.0 * (1.0 - x)).round() as u8;
    if v >= 0.0 {
        [255, t(v), t(v)]
    } else {
        [t(-v), t(-v), 255]
    }
}

/// A vehicle's rectangle (world points) from its pose: front at `(x, y)`, heading
/// `angle` (SUMO's: degrees, 0 = north, clockwise).
pub fn car_corners(v: &VehiclePose) -> [[f64; 2]; 4] {
    let a = v.angle.to_radians();
    let (hx, hy) = (a.sin(), a.cos());
    let (nx, ny) = (-hy * CAR_WIDTH / 2.0, hx * CAR_WIDTH / 2.0);
    let (bx, by) = (v.x - hx * CAR_LENGTH, v.y - hy * CAR_LENGTH);
    [
        [v.x + nx, v.y + ny],
        [v.x - nx, v.y - ny],
        [bx - nx, by - ny],
        [bx + nx, by + ny],
    ]
}

/// The colour of slot `id`'s vehicle: the ego, another agent, or a built-in driver.
pub fn car_colour(env: &ScenarioEnv, id: u32) -> [u8; 3] {
    match env.ego() {
        Some(e) if e == id as usize => EGO,
        Some(_) => BUILTIN,
        None if env.control() == Control::Builtin => BUILTIN,
        None => AGENT,
    }
}

/// Draws `env`'s current state into a new `w` × `h` RGB frame (row-major, `h * w * 3`
/// bytes); with `field`, each zone tinted by its pheromone value.
pub fn frame(env: &ScenarioEnv, scene: &Scene, w: usize, h: usize, field: bool) -> Vec<u8> {
    let mut c = Canvas::fit(w, h, scene.bounds);
    let lw = scene.lane_width().max(LANE_WIDTH * 0.5);
    for l in &scene.lanes {
        c.polyline(&l.shape, lw, LANE, 1.0);
    }
    if field {
        let values = env.field().values();
        for (z, v) in scene.zones.iter().zip(values) {
            c.polyline(&z.shape, z.width, field_colour(*v), 0.45);
        }
    }
    let mut active = Vec::new();
    scene.active_blockages(env, &mut active);
    if !active.is_empty() {
        let blockages = scene.blockages(env);
        for &i in &active {
            c.polyline(&blockages[i as usize].shape, lw, BLOCKAGE, 1.0);
        }
    }
    let mut poses = Vec::new();
    scene.vehicle_poses(env, &active, &mut poses);
    // The ego last, on top.
    poses.sort_by_key(|v| env.ego() == Some(v.id as usize));
    for v in &poses {
        c.fill(&car_corners(v), car_colour(env, v.id), 1.0);
    }
    c.px
}
