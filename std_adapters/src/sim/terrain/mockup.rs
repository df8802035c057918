//! The drone scenario's terrain: a 3 × 1.5 m lunar mock-up with 0.1 m of relief (the paper's
//! CNC-milled surface, §4), lying on a flat lab floor, open or inside the flight
//! room ([`RoomConfig`]). Seeded.

use super::craters::CraterField;
use super::room::RoomConfig;
use super::roughness::Roughness;
use super::{Dem, Terrain};
use crate::sim::raycast::Surface;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The mock-up and its floor.
#[derive(Clone, Debug, PartialEq)]
pub struct MockupConfig {
    /// Mock-up footprint (x, y), metres, centred on the origin.
    pub size: [f64; 2],
    /// Mock-up thickness where flat, metres (its top, before relief).
    pub thickness: f64,
    /// Relief amplitude scale, metres (total relief stays within `thickness`).
    pub relief: f64,
    /// Mock-up sample spacing, metres.
    pub spacing: f64,
    /// Floor side, metres, and its spacing.
    pub floor: [f64; 2],
    /// The flight room around it; `None` leaves the mock-up on an open floor (the scene
    /// the shipped drone models were trained and measured on).
    pub room: Option<RoomConfig>,
}

impl Default for MockupConfig {
    /// 3 × 1.5 m, 0.1 m thick, 2 mm samples, on an open 24 m floor at 2 cm.
    fn default() -> Self {
        MockupConfig {
            size: [3.0, 1.5],
            thickness: 0.1,
            relief: 0.04,
            spacing: 0.002,
            floor: [24.0, 0.02],
            room: None,
        }
    }
}

impl MockupConfig {
    /// The default mock-up inside the default flight room.
    pub fn in_room() -> Self {
        MockupConfig {
            room: Some(RoomConfig::default()),
            ..MockupConfig::default()
        }
    }

    /// Generates the mock-up of `seed` on its floor.
    pub fn generate(&self, seed: u64) -> Option<Terrain> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let [side, fs] = self.floor;
        let nf = (side / fs).round() as usize + 1;
        let mut floor =
            Dem::new(nf, nf, fs, [-side / 2.0, -side / 2.0], vec![0.0; nf * nf]).ok()?;
        Roughness {
            amplitude: 0.002,
            wavelength: 2.0,
            octaves: 3,
            hurst: 0.8,
        }
        .apply(&mut floor, rng.random(), |_, _| 1.0);
        if let Some(room) = &self.room {
            room.raise(&mut floor, [self.size[0] / 2.0, self.size[1] / 2.0], seed)?;
        }
        let floor = Surface::new(floor);
        // The mock-up level covers the slab and a margin of floor around it, snapped to the
        // floor grid; the slab's sides are one-cell ramps.
        let margin = 0.1;
        let snap = |v: f64| (v / fs).round() * fs;
        let (hx, hy) = (
            snap(self.size[0] / 2.0 + margin),
            snap(self.size[1] / 2.0 + margin),
        );
        let (nx, ny) = (
            (2.0 * hx / self.spacing).round() as usize + 1,
            (2.0 * hy / self.spacing).round() as usize + 1,
        );
        let base = Dem::from_fn(nx, ny, self.spacing, [-hx, -hy], |x, y| {
            floor.dem().height(x, y).unwrap_or(0.0)
        })
        .ok()?;
        let slab = [
            -self.size[0] / 2.0,
            self.size[0] / 2.0,
            -self.size[1] / 2.0,
            self.size[1] / 2.0,
        ];
        let mut relief = Dem::new(nx, ny, self.spacing, [-hx, -hy], vec![0.0; nx * ny]).ok()?;
        // Milled craters up to 0.6 m across would be 8 cm deep at full depth: the relief
        // parameter scales them (0.04 → 0.4 of a natural crater's depth).
        let scale = self.relief / 0.1;
        let craters = CraterField {
            d_min: 0.04,
            d_max: 0.6,
            exponent: 2.0,
            per_km2: 4.0e6,
        };
        for mut c in craters.sample(slab, &mut rng) {
            // Milled craters: shallow, so the relief stays within the slab.
            c.degradation = c.degradation.max(0.4);
            let mut one = Dem::new(nx, ny, self.spacing, [-hx, -hy], vec![0.0; nx * ny]).ok()?;
            c.stamp(&mut one);
            for (r, o) in relief.heights_mut().iter_mut().zip(one.heights()) {
                *r += o * scale as f32;
            }
        }
        Roughness {
            amplitude: 0.01 * scale,
            wavelength: 0.8,
            octaves: 4,
            hurst: 0.8,
        }
        .apply(&mut relief, rng.random(), |_, _| 1.0);
        let top = self.thickness * 0.5;
        let limit = (self.thickness * 0.5) as f32;
        let mut dem = base;
        let (sp, o) = (dem.spacing(), dem.origin());
        for (idx, (z, r)) in dem
            .heights_mut()
            .iter_mut()
            .zip(relief.heights())
            .enumerate()
        {
            let (x, y) = (o[0] + (idx % nx) as f64 * sp, o[1] + (idx / nx) as f64 * sp);
            let on_slab = x >= slab[0] && x <= slab[1] && y >= slab[2] && y <= slab[3];
            if on_slab {
                *z = (top as f32 + r.clamp(-limit, limit)).max(0.001);
            }
        }
        Terrain::new(vec![floor, Surface::new(dem)])
    }
}
