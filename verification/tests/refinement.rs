//! The refinement and its integrity monitor through the engine, on simulated sequences: a
//! cratered lunar descent (refined, never degenerate, far better than the network alone), a
//! flash LiDAR over a flat plane and a VLP-16 spinning in pure yaw over a smooth mock-up
//! (both degenerate: the network's pose stands), and bad input (no overlap, no normals, no
//! valid point, a wrong rotation prior), each ending in its documented health state.

use lidarpose_core::health::{
    HEALTH_AXIS_RZ, HEALTH_AXIS_TX, HEALTH_AXIS_TY, HEALTH_DEGENERATE, HEALTH_NETWORK_DISAGREES,
    HEALTH_PRIOR_DISAGREES, HEALTH_PRIOR_OVERRULED, HEALTH_REFINED, HEALTH_RESET, HEALTH_UNTRUSTED,
    HEALTH_WEAK_AXIS,
};
use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::RefineConfig;
use lidarpose_core::{Engine, EngineConfig, Error, RelativePose};
use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::{Descent, Flash, Scenario, Vlp16};
use lidarpose_verify::run::split_descents;
use lidarpose_verify::shipped::models_dir;
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

fn engines(scenario: Scenario, model: &str) -> (Engine, Engine) {
    let on = scenario.profile().engine_config();
    let off = EngineConfig {
        refine: RefineConfig::off(on.refine.sensor),
        ..on
    };
    let path = models_dir().join(model);
    (
        Engine::from_path(&path, on).expect("model"),
        Engine::from_path(&path, off).expect("model"),
    )
}

/// The point where the ray `o + t d` meets the surface `z = h(x, y)` (fixed-point
/// iteration, fine for gentle slopes), as the distance t.
fn hit(o: Vector3<f64>, d: Vector3<f64>, h: &dyn Fn(f64, f64) -> f64) -> Option<f64> {
    let mut t = (h(o.x, o.y) - o.z) / d.z;
    for _ in 0..20 {
        t = (h(o.x + t * d.x, o.y + t * d.y) - o.z) / d.z;
    }
    (t.is_finite() && t > 0.0).then_some(t)
}

/// A flash scan (128 × 128, 20°, the simulator's model) from `w_t_s` of the surface `h`.
fn flash_scan(w_t_s: &Isometry3<f64>, h: &dyn Fn(f64, f64) -> f64) -> Vec<[f32; 3]> {
    let flash = Flash::default();
    let mut out = Vec::new();
    for v in 0..flash.size[1] {
        for u in 0..flash.size[0] {
            let ds = Vector3::from(flash.direction(u, v));
            let dw = w_t_s.rotation * ds;
            if let Some(t) = hit(w_t_s.translation.vector, dw, h) {
                let p = ds * t;
                out.push([p.x as f32, p.y as f32, p.z as f32]);
            }
        }
    }
    out
}

/// A VLP-16 scan (16 rings, 0.2° columns) from `w_t_s` of the surface `h`, returns within
/// 10 m (the drone's window).
fn vlp16_scan(w_t_s: &Isometry3<f64>, h: &dyn Fn(f64, f64) -> f64) -> Vec<[f32; 3]> {
    rolling_vlp16_scan(w_t_s, &Isometry3::identity(), h)
}

/// Nadir-looking flash pose at (x, y, z): optical z down, x = −y_W, y = −x_W (the default
/// lander mount with the body level).
fn nadir(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    let r = nalgebra::Matrix3::from_columns(&[-Vector3::y(), -Vector3::x(), -Vector3::z()]);
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

/// The first lunar descent of the test split.
fn first_test_descent() -> Descent {
    split_descents(Scenario::LunarDescent, Split::Test)[0]
        .descent()
        .unwrap()
}

#[test]
fn a_cratered_descent_is_refined_never_degenerate_and_far_better_than_the_network() {
    let (mut on, mut off) = engines(Scenario::LunarDescent, "flight.onnx");
    let d = first_test_descent();
    let (mut err_on, mut err_off, mut min_eig) = (0.0f64, 0.0f64, f32::INFINITY);
    let mut prev: Option<Isometry3<f64>> = None;
    for f in d.iter().take(30) {
        let scan = f.xyz();
        let a = on.step(&scan, f.t_ns).unwrap();
        let b = off.step(&scan, f.t_ns).unwrap();
        if let Some(p) = prev {
            let gt = RelativePose::between(&p, &f.w_t_l);
            assert!(
                a.health.has(HEALTH_REFINED),
                "frame {}: {:?}",
                f.index,
                a.health
            );
            assert!(!a.health.has(HEALTH_DEGENERATE));
            assert!(!b.health.has(HEALTH_REFINED));
            err_on += f64::from((a.relative.translation - gt.translation).norm());
            err_off += f64::from((b.relative.translation - gt.translation).norm());
            min_eig = min_eig.min(a.health.refine_min_eigenvalue);
            assert!(a.health.refine_inlier_fraction > 0.9);
            // Every axis is pinned: no weak axis, finite standard deviations, and a unit
            // weak direction.
            assert!(!a.health.has(HEALTH_WEAK_AXIS), "{:?}", a.health);
            assert_eq!(a.health.refine_weak_axes, 0);
            assert!(a
                .health
                .refine_axis_sigma
                .iter()
                .all(|s| s.is_finite() && *s > 0.0));
            let d = a.health.refine_weak_direction;
            assert!(
                (d.iter().map(|v| v * v).sum::<f32>() - 1.0).abs() < 1e-4,
                "{d:?}"
            );
        } else {
            assert!(a.health.has(HEALTH_RESET));
        }
        prev = Some(f.w_t_l);
    }
    println!(
        "cratered descent: mean translation error refined {:.4} m, network {:.4} m; smallest eigenvalue {min_eig:.3e}",
        err_on / 29.0,
        err_off / 29.0
    );
    assert!(err_on < 0.2 * err_off);
    assert!(min_eig > 5.0 * lidarpose_core::refine::DEGENERACY_LIMIT);
}

#[test]
fn a_flat_plane_is_degenerate_and_the_network_pose_stands() {
    let (mut on, mut off) = engines(Scenario::LunarDescent, "flight.onnx");
    let flat = |_: f64, _: f64| 0.0;
    for k in 0..6u64 {
        let scan = flash_scan(&nadir(k as f64, 0.0, 300.0), &flat);
        let t = (k + 1) * 500_000_000;
        let a = on.step(&scan, t).unwrap();
        let b = off.step(&scan, t).unwrap();
        if k > 0 {
            println!(
                "flat plane: eigenvalue {:.3e}",
                a.health.refine_min_eigenvalue
            );
            assert!(a.health.has(HEALTH_DEGENERATE), "{:?}", a.health);
            assert!(!a.health.has(HEALTH_REFINED));
            assert_eq!(a.health.refine_status, 5);
            // The plane is normal to the boresight (the optical frame's z): the two in-plane
            // translations and the turn about the boresight are the weak axes, and the weak
            // direction lies among them; the tilts and the range stay pinned.
            assert!(a.health.has(HEALTH_WEAK_AXIS));
            assert_eq!(
                a.health.refine_weak_axes,
                HEALTH_AXIS_RZ | HEALTH_AXIS_TX | HEALTH_AXIS_TY,
                "{:?}",
                a.health.refine_axis_sigma
            );
            let d = a.health.refine_weak_direction;
            assert!(
                d[0].abs() < 1e-3 && d[1].abs() < 1e-3 && d[5].abs() < 1e-3,
                "{d:?}"
            );
            assert!(!a.health.trusted());
            assert_eq!(a.relative, b.relative);
        }
    }
}

#[test]
fn a_pure_yaw_spin_over_a_smooth_mockup_is_degenerate() {
    let (mut on, _) = engines(Scenario::DroneMockup, "flight_drone.onnx");
    // Gentle 1 cm swells over 8 m: smooth to a point-to-plane registration.
    let smooth = |x: f64, y: f64| 0.01 * (x / 4.0).sin() * (y / 4.0).cos();
    // The drone's VLP-16 mount (spin axis forward, the fan through nadir), 1.5 m up, the
    // body turning 2° a frame about the vertical.
    let mount = Vlp16::default().mount();
    for k in 0..6u64 {
        let yaw =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (2.0 * k as f64).to_radians());
        let body = Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.5), yaw);
        let scan = vlp16_scan(&(body * mount), &smooth);
        let a = on.step(&scan, (k + 1) * 100_000_000).unwrap();
        if k > 0 {
            println!(
                "pure yaw: eigenvalue {:.3e}",
                a.health.refine_min_eigenvalue
            );
            assert!(a.health.has(HEALTH_DEGENERATE), "{:?}", a.health);
            assert!(!a.health.trusted());
            // The smooth ground hides the turn and the horizontal slides: the weak direction
            // is one of them, and its largest component's axis is flagged weak.
            let d = a.health.refine_weak_direction;
            let axis = (0..6)
                .max_by(|&i, &j| d[i].abs().total_cmp(&d[j].abs()))
                .unwrap_or(0);
            assert!(a.health.has(HEALTH_WEAK_AXIS), "{:?}", a.health);
            assert_ne!(a.health.refine_weak_axes & (1 << axis), 0, "{:?}", a.health);
        }
    }
}

#[test]
fn bad_input_ends_in_documented_health_states_and_the_engine_goes_on() {
    let (mut on, mut off) = engines(Scenario::LunarDescent, "flight.onnx");
    let craters =
        |x: f64, y: f64| 8.0 * (x / 23.0).sin() * (y / 17.0).cos() + 3.0 * (x / 7.0).cos();
    let first = flash_scan(&nadir(0.0, 0.0, 300.0), &craters);
    on.step(&first, 500_000_000).unwrap();
    off.step(&first, 500_000_000).unwrap();

    // No overlap: the next scan is of ground 5 km away. Too few inliers: the network's pose.
    let far = flash_scan(&nadir(5000.0, 0.0, 300.0), &craters);
    let a = on.step(&far, 1_000_000_000).unwrap();
    let b = off.step(&far, 1_000_000_000).unwrap();
    assert_eq!(a.health.refine_status, 3, "{:?}", a.health);
    assert!(!a.health.has(HEALTH_REFINED));
    assert_eq!(a.relative, b.relative);

    // No normals: every point on one line (a ridge seen edge-on), so no cell has a plane.
    // Nothing constrains the motion: degenerate, the network's pose.
    let line: Vec<[f32; 3]> = (0..2000)
        .map(|i| [0.0, (i as f32 - 1000.0) * 0.05, 300.0])
        .collect();
    let a = on.step(&line, 1_500_000_000).unwrap();
    let b = off.step(&line, 1_500_000_000).unwrap();
    assert_eq!(a.health.refine_status, 5, "{:?}", a.health);
    assert!(a.health.has(HEALTH_DEGENERATE));
    assert_eq!(a.relative, b.relative);

    // No valid point: refused, nothing committed; the next good scan carries on.
    let nan = vec![[f32::NAN; 3]; 100];
    assert_eq!(
        on.step(&nan, 2_000_000_000).unwrap_err(),
        Error::NoValidPoints
    );
    let again = on.step(&line, 2_500_000_000).unwrap();
    assert_eq!(again.health.frames, 4);
}

#[test]
fn a_scan_with_no_point_on_the_grid_leaves_the_seed() {
    // The engine's projection refuses such a scan first; the refiner itself says NoPoints.
    use lidarpose_core::refine::{Fallback, Refiner};
    let craters = |x: f64, y: f64| 8.0 * (x / 23.0).sin() * (y / 17.0).cos();
    let mut r = Refiner::with_owned_storage(Sensor::FlashLunar.refine()).unwrap();
    r.prepare(&flash_scan(&nadir(0.0, 0.0, 300.0), &craters));
    r.commit();
    let behind: Vec<[f32; 3]> = flash_scan(&nadir(1.0, 0.0, 300.0), &craters)
        .iter()
        .map(|p| [p[0], p[1], -p[2]])
        .collect();
    assert_eq!(r.prepare(&behind), 0);
    let seed = RelativePose {
        rotation: Rotation3::identity(),
        translation: Vector3::new(-1.0, 0.0, 0.0),
    };
    let out = r.refine(&seed);
    assert_eq!(out.fallback, Some(Fallback::NoPoints));
    assert_eq!(out.relative, seed);
    // And a scan on the grid again is refined against the last committed one.
    r.prepare(&flash_scan(&nadir(1.0, 0.0, 300.0), &craters));
    let good = r.refine(&seed);
    assert!(good.applied(), "{good:?}");
}

#[test]
fn a_rotation_prior_seeds_the_refinement_and_a_wrong_one_is_flagged() {
    let (mut on, _) = engines(Scenario::LunarDescent, "flight.onnx");
    let d = first_test_descent();
    let frames: Vec<_> = d.iter().take(4).collect();
    assert_eq!(frames.len(), 4);
    let tilt = |deg: f32| Rotation3::from_axis_angle(&Vector3::x_axis(), deg.to_radians());
    // Frame k with the true rotation since frame k − 1, tilted by `off` degrees, as the prior.
    let with_prior = |engine: &mut Engine, k: usize, off: f32| {
        let gt = RelativePose::between(&frames[k - 1].w_t_l, &frames[k].w_t_l);
        let prior = tilt(off) * gt.rotation;
        let est = engine
            .step_with_prior(&frames[k].xyz(), frames[k].t_ns, Some(&prior))
            .unwrap();
        (est, gt)
    };
    on.step(&frames[0].xyz(), frames[0].t_ns).unwrap();
    // The true rotation as the prior: refined, no disagreement.
    let (good, _) = with_prior(&mut on, 1, 0.0);
    assert!(good.health.has(HEALTH_REFINED), "{:?}", good.health);
    assert!(!good.health.has(HEALTH_PRIOR_DISAGREES));
    // A prior 0.2° off (within the capture range: 4 m at 1.3 km, under two cell footprints):
    // the refinement corrects it, and 0.2° is within the disagreement limit.
    let (near, gt) = with_prior(&mut on, 2, 0.2);
    assert!(near.health.has(HEALTH_REFINED), "{:?}", near.health);
    assert!(!near.health.has(HEALTH_PRIOR_DISAGREES));
    let left = (near.relative.rotation.inverse() * gt.rotation)
        .angle()
        .to_degrees();
    assert!(left < 0.05, "{left}° left of a 0.2° prior error");
    // A prior 3° off (67 m at that range, out of reach): the monitor says so.
    let (bad, _) = with_prior(&mut on, 3, 3.0);
    println!("3° prior: {:?}", bad.health);
    assert!(!bad.health.trusted());
    assert!(bad.health.flags & (HEALTH_PRIOR_DISAGREES | HEALTH_NETWORK_DISAGREES) != 0);

    // With the refinement off the prior seeds nothing but is still checked, against the
    // network's rotation: 3° off is flagged, the true rotation is not.
    let (_, mut plain) = engines(Scenario::LunarDescent, "flight.onnx");
    plain.step(&frames[0].xyz(), frames[0].t_ns).unwrap();
    let (wrong, _) = with_prior(&mut plain, 1, 3.0);
    assert!(
        wrong.health.has(HEALTH_PRIOR_DISAGREES),
        "{:?}",
        wrong.health
    );
    assert!(!wrong.health.has(HEALTH_REFINED));
    let (right, _) = with_prior(&mut plain, 2, 0.0);
    assert!(
        !right.health.has(HEALTH_PRIOR_DISAGREES),
        "{:?}",
        right.health
    );
}

/// Issue #17, finding 6: a rotation prior wrong by 1, 2, 3 or 10° must not win silently.
/// Before, a prior 2–3° off pulled the refinement to a pose about 15 m per frame off, and
/// that pose was the output. Now the refinement from the prior's seed that parts from the
/// network is run again from the network's seed and the better-supported result is kept: the
/// output stays as accurate as without a prior, and the prior is flagged.
#[test]
fn a_wrong_rotation_prior_does_not_win() {
    let d = first_test_descent();
    let frames: Vec<_> = d.iter().take(13).collect();
    let cfg = Scenario::LunarDescent.profile().engine_config();
    let path = models_dir().join("flight.onnx");
    // Per frame (1..13): |T − T_gt| in metres and the rotation error in degrees.
    let errors = |off_deg: Option<f32>| -> Vec<(f64, f64, u32)> {
        let mut engine = Engine::from_path(&path, cfg).expect("model");
        engine
            .step(&frames[0].xyz(), frames[0].t_ns)
            .expect("reset frame");
        (1..frames.len())
            .map(|k| {
                let gt = RelativePose::between(&frames[k - 1].w_t_l, &frames[k].w_t_l);
                // A different axis each frame, so the error is not one lucky direction.
                let axis = nalgebra::Unit::new_normalize(Vector3::new(
                    (k as f32).cos(),
                    (k as f32).sin(),
                    0.3,
                ));
                let prior = off_deg
                    .map(|deg| Rotation3::from_axis_angle(&axis, deg.to_radians()) * gt.rotation);
                let est = engine
                    .step_with_prior(&frames[k].xyz(), frames[k].t_ns, prior.as_ref())
                    .expect("a good scan");
                let dt = (est.relative.translation - gt.translation).norm() as f64;
                let dr = (est.relative.rotation.inverse() * gt.rotation)
                    .angle()
                    .to_degrees() as f64;
                (dt, dr, est.health.flags)
            })
            .collect()
    };
    let base = errors(None);
    let worst = |e: &[(f64, f64, u32)]| {
        e.iter()
            .fold((0.0f64, 0.0f64), |(t, r), x| (t.max(x.0), r.max(x.1)))
    };
    let (base_t, base_r) = worst(&base);
    println!("no prior: worst {base_t:.3} m, {base_r:.4}°");
    for off in [0.0f32, 1.0, 2.0, 3.0, 10.0] {
        let e = errors(Some(off));
        let (t, r) = worst(&e);
        let overruled = e
            .iter()
            .filter(|x| x.2 & HEALTH_PRIOR_OVERRULED != 0)
            .count();
        let flagged = e
            .iter()
            .filter(|x| x.2 & HEALTH_PRIOR_DISAGREES != 0)
            .count();
        println!(
            "prior {off}° off: worst {t:.3} m, {r:.4}°; overruled {overruled}, flagged {flagged} of {}",
            e.len()
        );
        // As accurate as without a prior (15 m per frame before, at 2–3°).
        assert!(
            t <= base_t.max(0.05) * 1.5,
            "{off}°: {t} m against {base_t} m"
        );
        assert!(
            r <= base_r.max(0.01) * 1.5,
            "{off}°: {r}° against {base_r}°"
        );
        // The true rotation seeds the refinement alone; any wrong one is overruled.
        let want = if off == 0.0 { 0 } else { e.len() };
        assert_eq!(overruled, want, "{off}°: frames whose prior was overruled");
        if off >= 2.0 {
            // Beyond the 1° limit every frame says the prior was wrong.
            assert_eq!(
                flagged,
                e.len(),
                "{off}°: the prior is flagged on every frame"
            );
            assert!(e.iter().all(|x| x.2 & HEALTH_UNTRUSTED != 0));
        }
    }
}

/// The per-axis figures over the first test descent of each scenario (the "Per-axis trust"
/// table of models/train/results/per-axis-trust.md, printed with `--nocapture`): on the cratered lunar descent no axis
/// is weak, the least constrained motion is the turn about the boresight, and its standard
/// deviation is the size of the shipped system's yaw error. On the drone mock-up the axes
/// the profile's remapped refinement leaves at the network's value are marked: the
/// along-track translation (Velodyne z, across the rings) on every frame, with the turns
/// about x and y, and never the range axis x (issue #19, must-show 5).
#[test]
fn per_axis_trust_over_the_first_test_descents() {
    for (scenario, model) in [
        (Scenario::LunarDescent, "flight.onnx"),
        (Scenario::DroneMockup, "flight_drone.onnx"),
    ] {
        let (mut on, _) = engines(scenario, model);
        let d = split_descents(scenario, Split::Test)[0].descent().unwrap();
        let mut sigmas: Vec<[f32; 6]> = Vec::new();
        let (mut weak, mut yaw_weakest, mut yaw_err) = (0, 0, 0.0f64);
        let mut weak_by_axis = [0usize; 6];
        let mut prev: Option<Isometry3<f64>> = None;
        for f in d.iter() {
            let a = on.step(&f.xyz(), f.t_ns).unwrap();
            if let Some(p) = prev {
                let h = a.health;
                sigmas.push(h.refine_axis_sigma);
                weak += usize::from(h.has(HEALTH_WEAK_AXIS));
                for (i, w) in weak_by_axis.iter_mut().enumerate() {
                    *w += usize::from(h.refine_weak_axes & (1 << i) != 0);
                }
                let w = h.refine_weak_direction;
                yaw_weakest += usize::from((0..6).all(|i| w[2].abs() >= w[i].abs()));
                let gt = RelativePose::between(&p, &f.w_t_l);
                let e = gt.rotation.inverse() * a.relative.rotation;
                yaw_err += f64::from(e.scaled_axis().z.abs());
            }
            prev = Some(f.w_t_l);
        }
        let n = sigmas.len();
        let quantile = |axis: usize, q: f64| {
            let mut v: Vec<f32> = sigmas.iter().map(|s| s[axis]).collect();
            v.sort_by(f32::total_cmp);
            v[((n - 1) as f64 * q).round() as usize]
        };
        let show = |q: f64| {
            let r: Vec<String> = (0..3)
                .map(|i| format!("{:.4}", quantile(i, q).to_degrees()))
                .collect();
            let t: Vec<String> = (3..6)
                .map(|i| format!("{:.2}", quantile(i, q) * 1e3))
                .collect();
            format!(
                "rx/ry/rz {} deg, tx/ty/tz {} mm",
                r.join(" / "),
                t.join(" / ")
            )
        };
        let yaw_mae_deg = (yaw_err / n as f64).to_degrees();
        println!(
            "{scenario:?}: {n} estimates, {weak} with a weak axis, turn about the sensor's z \
             weakest on {yaw_weakest}; sigma median {}; largest {}; yaw error (sensor z) {yaw_mae_deg:.4} deg",
            show(0.5),
            show(1.0)
        );
        println!("{scenario:?}: weak frames by axis rx ry rz tx ty tz {weak_by_axis:?}");
        if scenario == Scenario::DroneMockup {
            // The along-track axis (Velodyne z, across the rings), which the remapped
            // refinement leaves at the network's value, is marked on most frames, ...
            assert!(weak_by_axis[5] * 10 > n * 8, "{weak_by_axis:?} of {n}");
            // ... and the axes the scans do fix (the range axis x, down at the floor) never.
            assert_eq!(weak_by_axis[3], 0, "{weak_by_axis:?}");
        } else {
            assert_eq!(weak, 0, "{scenario:?}");
        }
        if scenario == Scenario::LunarDescent {
            assert!(yaw_weakest * 10 > n * 9, "{yaw_weakest} of {n}");
            let yaw_sigma_deg = f64::from(quantile(2, 0.5).to_degrees());
            assert!(
                yaw_sigma_deg > yaw_mae_deg / 3.0 && yaw_sigma_deg < 3.0 * yaw_mae_deg,
                "yaw sigma {yaw_sigma_deg} against error {yaw_mae_deg}"
            );
        }
    }
}

/// A VLP-16 sweep fired from a moving sensor: column c from `start * motion^s`,
/// `s = c / columns` (the simulator's rolling model), each point in the sensor frame of its
/// own firing instant; returns within 10 m, as [`vlp16_scan`].
fn rolling_vlp16_scan(
    start: &Isometry3<f64>,
    motion: &Isometry3<f64>,
    h: &dyn Fn(f64, f64) -> f64,
) -> Vec<[f32; 3]> {
    let lidar = Vlp16::default();
    let mut out = Vec::new();
    for col in 0..lidar.columns() {
        let s = col as f64 / lidar.columns() as f64;
        let at = start
            * Isometry3::from_parts(
                Translation3::from(motion.translation.vector * s),
                UnitQuaternion::from_scaled_axis(motion.rotation.scaled_axis() * s),
            );
        for ring in 0..lidar.elevations_deg.len() {
            let ds = Vector3::from(lidar.direction(ring, col));
            let dw = at.rotation * ds;
            if dw.z >= -1e-3 {
                continue;
            }
            if let Some(t) = hit(at.translation.vector, dw, h).filter(|t| *t < 10.0) {
                let p = ds * t;
                out.push([p.x as f32, p.y as f32, p.z as f32]);
            }
        }
    }
    out
}

/// Deskew (issue #19): the older sweep is fired while hovering, the newer while moving
/// 20 cm and turning 2° per frame, so only the newer is smeared. Seeded with the true pose,
/// the refinement of the raw sweeps is pulled off by the smear (139 mm); with each sweep
/// deskewed by its own motion it lands within the error of an unsmeared pair (5.3 mm
/// against 2.2 mm).
#[test]
fn a_smeared_sweep_is_deskewed_before_the_refinement() {
    use lidarpose_core::refine::deskew::SweepMotion;
    use lidarpose_core::refine::Refiner;
    let ground = |x: f64, y: f64| 0.25 * (x / 1.3).sin() * (y / 0.9).cos() + 0.15 * (x / 0.6).cos();
    let mount = Vlp16::default().mount();
    let hover = Isometry3::identity();
    let moving = Isometry3::from_parts(
        Translation3::new(0.2, 0.05, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2f64.to_radians()),
    );
    // The sensor's motion over a frame, in its own frame: the body's, seen through the mount.
    let sensor_motion = |body: &Isometry3<f64>| mount.inverse() * body * mount;
    let body0 = Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.5), UnitQuaternion::identity());
    let body1 = body0 * moving;
    let older = rolling_vlp16_scan(&(body0 * mount), &sensor_motion(&hover), &ground);
    let newer = rolling_vlp16_scan(&(body1 * mount), &sensor_motion(&moving), &ground);
    let truth = RelativePose::between(&(body0 * mount), &(body1 * mount));
    // eq. 1's pose of a frame with the given sensor motion (the inverse of that motion).
    let frame = |m: &Isometry3<f64>| {
        let inv = m.inverse();
        RelativePose {
            rotation: inv.rotation.to_rotation_matrix().cast(),
            translation: inv.translation.vector.cast(),
        }
    };
    let error = |older: &[[f32; 3]], newer: &[[f32; 3]], deskew: bool| {
        let cfg = Sensor::Vlp16Drone.refine();
        let mut r = Refiner::with_owned_storage(cfg).unwrap();
        let sweep =
            |m: &Isometry3<f64>| deskew.then(|| SweepMotion::from_frame(&frame(m)).unwrap());
        r.prepare_deskewed(older, sweep(&sensor_motion(&hover)).as_ref());
        r.commit();
        r.prepare_deskewed(newer, sweep(&sensor_motion(&moving)).as_ref());
        let out = r.refine(&truth);
        assert!(out.applied(), "deskew {deskew}: {:?}", out.fallback);
        (out.relative.translation - truth.translation).norm()
    };
    let (raw, deskewed) = (error(&older, &newer, false), error(&older, &newer, true));
    // The same two stamps without any smear: what the refinement reaches on this scene.
    let frozen = |body: &Isometry3<f64>| rolling_vlp16_scan(&(body * mount), &hover, &ground);
    let unsmeared = error(&frozen(&body0), &frozen(&body1), false);
    println!(
        "smeared sweep: translation error raw {:.2} mm, deskewed {:.2} mm, unsmeared {:.2} mm",
        raw * 1e3,
        deskewed * 1e3,
        unsmeared * 1e3
    );
    assert!(deskewed < 0.1 * raw, "raw {raw} m, deskewed {deskewed} m");
    // The deskewed sweep samples the ground at other places than the frozen one: the same
    // order of error, not the same error.
    assert!(
        deskewed < 3.0 * unsmeared,
        "deskewed {deskewed} m, unsmeared {unsmeared} m"
    );
}

/// The local map (issue #19, item 2) on a sequence over wavy ground: 30 VLP-16 sweeps 2 cm
/// and 0.3° apart, each registered from a seed 1 cm and 0.1° off the truth, against the
/// older sweep alone or against the map of the sweeps before it. Both land within
/// millimetres of the truth on every frame (worst 5.5 and 9.3 mm), but the pair's errors add
/// up along the sequence (39.5 mm at the end) and the map's do not (1.6 mm).
#[test]
fn the_local_map_registers_a_sequence_from_a_perturbed_seed() {
    use lidarpose_core::refine::{BackEnd, Refiner};
    let ground = |x: f64, y: f64| 0.25 * (x / 1.3).sin() * (y / 0.9).cos() + 0.15 * (x / 0.6).cos();
    let mount = Vlp16::default().mount();
    let step = Isometry3::from_parts(
        Translation3::new(0.02, 0.005, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3f64.to_radians()),
    );
    let body0 = Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.5), UnitQuaternion::identity());
    let frames = 30;
    let scans: Vec<(Isometry3<f64>, Vec<[f32; 3]>)> = (0..frames)
        .map(|k| {
            let mut body = body0;
            for _ in 0..k {
                body *= step;
            }
            let s = body * mount;
            (s, vlp16_scan(&s, &ground))
        })
        .collect();
    let off = RelativePose {
        rotation: Rotation3::from_axis_angle(&Vector3::x_axis(), 0.1f32.to_radians()),
        translation: Vector3::new(0.01, 0.0, 0.0),
    };
    let mut results = Vec::new();
    for back_end in [BackEnd::FrameToFrame, BackEnd::LocalMap] {
        // The full Gauss–Newton step: this scene constrains every axis.
        let cfg = RefineConfig {
            back_end,
            remap_eigenvalue: 0.0,
            ..Sensor::Vlp16Drone.refine()
        };
        let mut r = Refiner::with_owned_storage(cfg).unwrap();
        let (mut worst, mut end) = (0.0f32, Isometry3::identity());
        for (k, (pose, scan)) in scans.iter().enumerate() {
            r.prepare(scan);
            if k == 0 {
                r.commit();
                continue;
            }
            let truth = RelativePose::between(&scans[k - 1].0, pose);
            let seed = RelativePose {
                rotation: off.rotation * truth.rotation,
                translation: truth.translation + off.translation,
            };
            let out = r.refine(&seed);
            assert!(out.applied(), "{back_end:?} frame {k}: {:?}", out.fallback);
            worst = worst.max((out.relative.translation - truth.translation).norm());
            r.commit_with(&out.relative);
            let rel = Isometry3::from_parts(
                Translation3::from(out.relative.translation.cast::<f64>()),
                UnitQuaternion::from_rotation_matrix(&out.relative.rotation.cast::<f64>()),
            );
            end *= rel.inverse();
        }
        let true_end = scans[0].0.inverse() * scans[frames - 1].0;
        let drift = (end.translation.vector - true_end.translation.vector).norm();
        println!(
            "{back_end:?}: worst frame {:.2} mm, end drift {:.2} mm",
            worst * 1e3,
            drift * 1e3
        );
        results.push((worst, drift));
    }
    let [(pair_worst, pair_drift), (map_worst, map_drift)] = results[..] else {
        unreachable!()
    };
    // Each frame near the truth from a seed 1 cm off, both ways.
    assert!(pair_worst < 0.01 && map_worst < 0.015, "{results:?}");
    // The pair's per-frame errors add up; the map's do not.
    assert!(
        map_drift < 0.005 && map_drift < 0.25 * pair_drift,
        "{results:?}"
    );
}

/// Seeded with the truth on a drone descent (the first of the validation split, on which
/// the profile's remap threshold was chosen), the full Gauss–Newton step walks off the truth
/// along the track (Velodyne z, across the rings) and about x, where the pair's cost has its
/// minimum elsewhere, farther than the network alone is; with the profile's solution
/// remapping it keeps the seed there. The local map, built at the true poses, walks off the
/// truth across the fan more than the pair does (models/train/results/drone-remapping-and-local-map.md).
#[test]
fn seeded_with_the_truth_the_remapped_drone_refinement_keeps_it_along_the_track() {
    use lidarpose_core::refine::Refiner;
    let d = split_descents(Scenario::DroneMockup, Split::Val)[0]
        .descent()
        .unwrap();
    let frames: Vec<_> = d.iter().collect();
    let shipped = Sensor::Vlp16Drone.refine();
    assert!(shipped.remap_eigenvalue > 0.0);
    let mut mae = Vec::new();
    for remap in [0.0, shipped.remap_eigenvalue] {
        let cfg = RefineConfig {
            remap_eigenvalue: remap,
            ..shipped
        };
        let mut r = Refiner::with_owned_storage(cfg).unwrap();
        let (mut tz_mm, mut rx_deg, mut n) = (0.0f64, 0.0f64, 0);
        for (k, f) in frames.iter().enumerate() {
            r.prepare(&f.xyz());
            if k > 0 {
                let truth = RelativePose::between(&frames[k - 1].w_t_l, &f.w_t_l);
                let out = r.refine(&truth);
                assert!(
                    out.applied(),
                    "remap {remap}, frame {k}: {:?}",
                    out.fallback
                );
                let e = (truth.rotation.inverse() * out.relative.rotation).scaled_axis();
                rx_deg += f64::from(e.x.abs()).to_degrees();
                tz_mm += f64::from((out.relative.translation - truth.translation).z.abs()) * 1e3;
                n += 1;
            }
            r.commit();
        }
        mae.push((tz_mm / n as f64, rx_deg / n as f64));
    }
    // The local map (full step), built at the true poses, on the same frames: it walks off
    // the truth across the fan (y) more than the pair does.
    let map_cfg = RefineConfig {
        remap_eigenvalue: 0.0,
        back_end: lidarpose_core::refine::BackEnd::LocalMap,
        ..shipped
    };
    let mut m = Refiner::with_owned_storage(map_cfg).unwrap();
    let mut pair = Refiner::with_owned_storage(RefineConfig {
        remap_eigenvalue: 0.0,
        ..shipped
    })
    .unwrap();
    let (mut map_err, mut pair_err, mut frames_in) = ([0.0f64; 2], [0.0f64; 2], 0);
    for (k, f) in frames.iter().enumerate() {
        m.prepare(&f.xyz());
        pair.prepare(&f.xyz());
        if k == 0 {
            m.commit();
            pair.commit();
            continue;
        }
        let truth = RelativePose::between(&frames[k - 1].w_t_l, &f.w_t_l);
        for (r, err) in [(&m, &mut map_err), (&pair, &mut pair_err)] {
            let out = r.refine(&truth);
            let e = (truth.rotation.inverse() * out.relative.rotation).scaled_axis();
            err[0] += f64::from((out.relative.translation - truth.translation).y.abs()) * 1e3;
            err[1] += f64::from(e.y.abs()).to_degrees();
        }
        frames_in += 1;
        m.commit_with(&truth);
        pair.commit();
    }
    let per = |e: [f64; 2]| e.map(|v| v / frames_in as f64);
    let (map_err, pair_err) = (per(map_err), per(pair_err));
    println!("drone, (ty mm, ry deg) MAE per frame from the truth: local map {map_err:?}, pair {pair_err:?}");
    assert!(
        map_err[0] > pair_err[0],
        "map {map_err:?}, pair {pair_err:?}"
    );

    // The network alone on the same frames, for scale.
    let (_, mut off) = engines(Scenario::DroneMockup, "flight_drone.onnx");
    let (mut tz_mm, mut rx_deg, mut n) = (0.0f64, 0.0f64, 0);
    for (k, f) in frames.iter().enumerate() {
        let est = off.step(&f.xyz(), f.t_ns).unwrap();
        if k > 0 {
            let truth = RelativePose::between(&frames[k - 1].w_t_l, &f.w_t_l);
            let e = (truth.rotation.inverse() * est.relative.rotation).scaled_axis();
            rx_deg += f64::from(e.x.abs()).to_degrees();
            tz_mm += f64::from((est.relative.translation - truth.translation).z.abs()) * 1e3;
            n += 1;
        }
    }
    let network = (tz_mm / n as f64, rx_deg / n as f64);
    println!(
        "drone, (tz mm, rx deg) MAE per frame: truth-seeded full step {:?}, remapped {:?}; \
         the network alone {network:?}",
        mae[0], mae[1]
    );
    // Measured: (13.0 mm, 0.33°) and (0.06 mm, 0.001°); the network (4.4 mm, 0.36°).
    assert!(mae[0].0 > 5.0 && mae[0].1 > 0.1, "{mae:?}");
    assert!(mae[1].0 < 0.5 && mae[1].1 < 0.01, "{mae:?}");
    // From the truth, the full step ends farther off along the track than the network.
    assert!(mae[0].0 > 2.0 * network.0, "{mae:?} against {network:?}");
}
