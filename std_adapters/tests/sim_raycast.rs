//! Ray casting against analytic surfaces: hits lie on the surface within 1 mm, and they are
//! the first crossing along the ray.

use lidarpose_std::sim::terrain::Dem;
use lidarpose_std::sim::{Ray, Surface};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// Casts `n` random downward-ish rays from above the DEM and checks every hit against the
/// analytic surface `z(x, y)`: on it within `tol`, and the ray above it before the hit.
fn check(surface: &Surface, z: impl Fn(f64, f64) -> f64, n: usize, tol: f64) -> usize {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let [x0, x1, y0, y1] = surface.dem().bounds();
    let mut hits = 0;
    for _ in 0..n {
        // Aim at a point of the surface from above: the ray must hit, at that point or at
        // an earlier crossing.
        let (tx, ty) = (rng.random_range(x0..x1), rng.random_range(y0..y1));
        let target = [tx, ty, z(tx, ty)];
        let origin = [
            (tx + rng.random_range(-10.0..10.0)).clamp(x0, x1),
            (ty + rng.random_range(-10.0..10.0)).clamp(y0, y1),
            surface.z_max() + rng.random_range(0.5..30.0),
        ];
        let dir = unit([
            target[0] - origin[0],
            target[1] - origin[1],
            target[2] - origin[2],
        ]);
        let ray = Ray { origin, dir };
        let Some(t) = surface.cast(&ray, 0.0, 1e4) else {
            panic!("a ray aimed at the surface missed it: {ray:?}");
        };
        hits += 1;
        let p = ray.at(t);
        let err = (p[2] - z(p[0], p[1])).abs();
        assert!(err <= tol, "hit {p:?} is {err} m off the surface");
        for k in 1..20 {
            let q = ray.at(t * k as f64 / 20.0);
            if surface.dem().contains(q[0], q[1]) {
                assert!(
                    q[2] >= z(q[0], q[1]) - tol,
                    "the ray was below the surface before the hit"
                );
            }
        }
    }
    hits
}

#[test]
fn hits_on_a_tilted_plane_are_exact() {
    let z = |x: f64, y: f64| 0.3 * x - 0.2 * y + 5.0;
    let dem = Dem::from_fn(257, 129, 0.5, [-20.0, 10.0], z).unwrap();
    let surface = Surface::new(dem);
    assert_eq!(check(&surface, z, 5000, 1e-4), 5000);
}

#[test]
fn hits_on_a_spherical_bowl_are_within_a_millimetre() {
    // A bowl of radius 10 m over ±6 m (walls up to 58° steep at the corners); the bilinear
    // interpolant departs from the sphere by at most h²/8 · z'' ≈ 1e-4 m at h = 2.5 cm.
    let r = 10.0;
    let z = move |x: f64, y: f64| r - (r * r - (x * x + y * y)).sqrt();
    let dem = Dem::from_fn(481, 481, 0.025, [-6.0, -6.0], z).unwrap();
    let surface = Surface::new(dem);
    assert_eq!(check(&surface, z, 5000, 1e-3), 5000);
}

#[test]
fn grazing_and_vertical_rays() {
    let z = |x: f64, _y: f64| 0.01 * x;
    let dem = Dem::from_fn(101, 101, 1.0, [0.0, 0.0], z).unwrap();
    let surface = Surface::new(dem);
    // Straight down.
    let ray = Ray {
        origin: [50.25, 50.75, 10.0],
        dir: [0.0, 0.0, -1.0],
    };
    let t = surface.cast(&ray, 0.0, 100.0).unwrap();
    // Heights are stored as f32: 1e-6 m is their rounding at this height.
    assert!((ray.at(t)[2] - 0.5025).abs() < 1e-6);
    // Nearly horizontal, along a grid line.
    let ray = Ray {
        origin: [0.0, 30.0, 1.0],
        dir: unit([1.0, 0.0, -0.001]),
    };
    let t = surface.cast(&ray, 0.0, 1e3).unwrap();
    let p = ray.at(t);
    assert!((p[2] - z(p[0], p[1])).abs() < 1e-6);
    // Pointing up, or off the DEM: no hit.
    let up = Ray {
        origin: [50.0, 50.0, 10.0],
        dir: [0.0, 0.0, 1.0],
    };
    assert!(surface.cast(&up, 0.0, 100.0).is_none());
    let away = Ray {
        origin: [-5.0, 50.0, 10.0],
        dir: unit([-1.0, 0.0, -0.1]),
    };
    assert!(surface.cast(&away, 0.0, 1e3).is_none());
    // t_max shorter than the distance to the ground: no hit.
    let short = Ray {
        origin: [50.0, 50.0, 10.0],
        dir: [0.0, 0.0, -1.0],
    };
    assert!(surface.cast(&short, 0.0, 5.0).is_none());
}
