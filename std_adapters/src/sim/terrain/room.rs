//! The lab around the drone scenario's mock-up (paper §4.2, Fig. 18): the flight room's walls
//! and what stands on its floor (motion-capture tripods, crates), drawn from a seed and raised
//! into the floor's heightfield.
//!
//! The paper's VLP-16 is mounted with its spin axis horizontal (Fig. 17), so its 360° fan
//! sweeps the floor, both walls and the air above: in the real experiment it saw the room, not
//! only the mock-up. Without the room, the simulated scene showed a frame-to-frame sensor
//! almost nothing of the drone's motion along its track (models/train/results/drone-why-short.md,
//! which also measures what the room changes).
//!
//! Everything is a heightfield, as the ray caster needs: a wall is the floor raised by its
//! height over one floor cell (2 cm), a crate or a tripod a raised rotated rectangle. There is
//! no ceiling: rays over the walls escape.

use super::Dem;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// The flight room's ranges; each seed draws one room from them.
#[derive(Clone, Debug, PartialEq)]
pub struct RoomConfig {
    /// Room width range (its side along the room's own y axis), metres.
    pub width: [f64; 2],
    /// Room length range (along the room's own x axis), metres.
    pub length: [f64; 2],
    /// Wall height, metres.
    pub wall_height: f64,
    /// Largest offset of the room's centre from the mock-up's, metres (each axis).
    pub offset: f64,
    /// Crates: count range.
    pub crates: [usize; 2],
    /// Motion-capture tripods, anywhere in the room: count range.
    pub tripods: [usize; 2],
    /// Clear margin kept around the mock-up, metres (the drone flies above it).
    pub clearance: f64,
}

impl Default for RoomConfig {
    /// A 6–9 × 8–12 m room with 3.5 m walls, 6–12 crates and 6–10 tripods.
    fn default() -> Self {
        RoomConfig {
            width: [6.0, 9.0],
            length: [8.0, 12.0],
            wall_height: 3.5,
            offset: 0.5,
            crates: [6, 12],
            tripods: [6, 10],
            clearance: 0.4,
        }
    }
}

/// A raised rotated rectangle: centre, half sides, heading (sin, cos of its yaw) and height
/// above the floor.
#[derive(Copy, Clone, Debug, PartialEq)]
struct Block {
    centre: [f64; 2],
    half: [f64; 2],
    heading: (f64, f64),
    height: f64,
}

impl Block {
    fn new(centre: [f64; 2], half: [f64; 2], yaw: f64, height: f64) -> Self {
        Block {
            centre,
            half,
            heading: yaw.sin_cos(),
            height,
        }
    }

    /// (x, y) in the rectangle's own axes, from its centre.
    fn local(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let (s, c) = self.heading;
        (c * dx + s * dy, -s * dx + c * dy)
    }

    /// The point at (u, v) in the rectangle's own axes.
    fn world(&self, u: f64, v: f64) -> [f64; 2] {
        let (s, c) = self.heading;
        [
            self.centre[0] + c * u - s * v,
            self.centre[1] + s * u + c * v,
        ]
    }

    /// Whether (x, y) lies inside the rectangle.
    fn contains(&self, x: f64, y: f64) -> bool {
        let (u, v) = self.local(x, y);
        u.abs() <= self.half[0] && v.abs() <= self.half[1]
    }

    /// The radius of the circle around it.
    fn radius(&self) -> f64 {
        self.half[0].hypot(self.half[1])
    }
}

impl RoomConfig {
    /// Raises the room of `seed` into `floor`, around a mock-up of half sides `slab` centred
    /// on the origin. Returns `None`, with `floor` untouched, for an inverted size or offset
    /// range or a room that does not fit the floor. An inverted count range gives its lower
    /// end.
    pub fn raise(&self, floor: &mut Dem, slab: [f64; 2], seed: u64) -> Option<()> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xA7E4_A000_0000_0001);
        let draw = |rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]| {
            (lo < hi)
                .then(|| rng.random_range(lo..hi))
                .or((lo == hi).then_some(lo))
        };
        let centre = [
            draw(&mut rng, [-self.offset, self.offset])?,
            draw(&mut rng, [-self.offset, self.offset])?,
        ];
        let half = [
            draw(&mut rng, self.length)? / 2.0,
            draw(&mut rng, self.width)? / 2.0,
        ];
        let room = Block::new(centre, half, rng.random_range(0.0..PI), self.wall_height);
        let [bx0, bx1, by0, by1] = floor.bounds();
        let fits = [bx0, bx1, by0, by1]
            .iter()
            .all(|b| b.abs() > room.centre[0].abs().max(room.centre[1].abs()) + room.radius());
        if !fits {
            return None;
        }
        let allowed = |b: &Block| {
            // The block's circle stays clear of the mock-up's margin and inside the room.
            let clear = self.clearance + b.radius();
            let outside_slab =
                b.centre[0].abs() > slab[0] + clear || b.centre[1].abs() > slab[1] + clear;
            let (u, v) = room.local(b.centre[0], b.centre[1]);
            let inside = u.abs() + b.radius() < room.half[0] && v.abs() + b.radius() < room.half[1];
            outside_slab && inside
        };
        let mut blocks = Vec::new();
        let place = |rng: &mut ChaCha8Rng, make: &dyn Fn(&mut ChaCha8Rng, [f64; 2]) -> Block| {
            // Rejection sampling inside the room; a bounded number of tries.
            (0..200).find_map(|_| {
                let (u, v) = (
                    rng.random_range(-room.half[0]..room.half[0]),
                    rng.random_range(-room.half[1]..room.half[1]),
                );
                let b = make(rng, room.world(u, v));
                allowed(&b).then_some(b)
            })
        };
        let crate_at = |rng: &mut ChaCha8Rng, centre: [f64; 2]| {
            let half = [rng.random_range(0.15..0.6), rng.random_range(0.15..0.45)];
            let yaw = rng.random_range(0.0..PI);
            Block::new(centre, half, yaw, rng.random_range(0.3..1.2))
        };
        // A camera on a tripod, seen as a 10–16 cm column 1.8–2.6 m tall.
        let tripod_at = |rng: &mut ChaCha8Rng, centre: [f64; 2]| {
            let side = rng.random_range(0.05..0.08);
            let yaw = rng.random_range(0.0..PI);
            Block::new(centre, [side, side], yaw, rng.random_range(1.8..2.6))
        };
        let crates = rng.random_range(self.crates[0]..=self.crates[1].max(self.crates[0]));
        for _ in 0..crates {
            blocks.extend(place(&mut rng, &crate_at));
        }
        let tripods = rng.random_range(self.tripods[0]..=self.tripods[1].max(self.tripods[0]));
        for _ in 0..tripods {
            blocks.extend(place(&mut rng, &tripod_at));
        }
        let (h, [ox, oy], nx) = (floor.spacing(), floor.origin(), floor.nx());
        for (k, z) in floor.heights_mut().iter_mut().enumerate() {
            let (x, y) = (ox + (k % nx) as f64 * h, oy + (k / nx) as f64 * h);
            if !room.contains(x, y) {
                *z += room.height as f32;
            } else if let Some(b) = blocks.iter().find(|b| b.contains(x, y)) {
                *z += b.height as f32;
            }
        }
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat_floor() -> Dem {
        Dem::new(601, 601, 0.04, [-12.0, -12.0], vec![0.0; 601 * 601]).expect("floor")
    }

    /// Heights along a ray from the origin at `angle`, every 4 cm out to 12 m.
    fn profile(dem: &Dem, angle: f64) -> Vec<(f64, f64)> {
        (0..300)
            .map(|i| {
                let r = i as f64 * 0.04;
                let (x, y) = (r * angle.cos(), r * angle.sin());
                (r, dem.height(x, y).unwrap_or(f64::NAN))
            })
            .collect()
    }

    #[test]
    fn walls_enclose_the_mock_up_and_its_margin_stays_clear() {
        let cfg = RoomConfig::default();
        for seed in 0..6 {
            let mut dem = flat_floor();
            cfg.raise(&mut dem, [1.5, 0.75], seed).expect("room fits");
            // Every direction meets a wall of the configured height within the largest room's
            // reach, and nothing rises inside the mock-up's footprint and clearance.
            for k in 0..16 {
                let p = profile(&dem, k as f64 * PI / 8.0);
                let wall = p.iter().find(|(_, z)| *z >= cfg.wall_height - 1e-3);
                let (r, _) = wall.expect("a wall in every direction");
                assert!(
                    *r >= 2.5 && *r <= 8.3,
                    "seed {seed}: wall at {r} m, outside the room's range"
                );
            }
            for (i, z) in dem.heights().iter().enumerate() {
                let (x, y) = (
                    -12.0 + (i % 601) as f64 * 0.04,
                    -12.0 + (i / 601) as f64 * 0.04,
                );
                if x.abs() < 1.5 + cfg.clearance && y.abs() < 0.75 + cfg.clearance {
                    assert_eq!(*z, 0.0, "seed {seed}: something stands at ({x}, {y})");
                }
            }
            // Crates and tripods stand inside: heights strictly between floor and wall.
            let inside = dem
                .heights()
                .iter()
                .filter(|z| **z > 0.0 && **z < cfg.wall_height as f32 - 1e-3)
                .count();
            assert!(
                inside > 100,
                "seed {seed}: only {inside} raised cells inside"
            );
        }
    }

    #[test]
    fn the_room_is_the_seeds() {
        let cfg = RoomConfig::default();
        let room = |seed| {
            let mut dem = flat_floor();
            cfg.raise(&mut dem, [1.5, 0.75], seed).expect("room fits");
            dem
        };
        assert_eq!(room(3), room(3));
        assert_ne!(room(3), room(4));
    }

    #[test]
    fn an_inverted_range_or_a_room_larger_than_the_floor_is_refused() {
        let mut dem = flat_floor();
        let big = RoomConfig {
            length: [30.0, 31.0],
            ..RoomConfig::default()
        };
        assert_eq!(big.raise(&mut dem, [1.5, 0.75], 1), None);
        let inverted = RoomConfig {
            width: [9.0, 6.0],
            ..RoomConfig::default()
        };
        assert_eq!(inverted.raise(&mut dem, [1.5, 0.75], 1), None);
        assert!(
            dem.heights().iter().all(|z| *z == 0.0),
            "a refused room left a mark"
        );
    }
}
