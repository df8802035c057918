//! The refinement on real data: two consecutive HDL-32E scans (../shared/data/scans, binary
//! PCD, unorganized: 69,088 and 69,792 points, the invalid returns dropped and the order not
//! the sensor's), registered from the identity on the HDL-32E's grid, against the two
//! independent estimates shipped with them (fast_gicp and small_gicp, which agree with each
//! other to 1.9 cm and 0.23°). No network: the refinement alone, as the geometric baseline.
//! From the identity, 0.5 m and 0.7° off, it needs more than the flight presets' 6 iterations
//! (which start from the network's seed): 16 iterations over every second cell. With (6, 6)
//! it stops 5.6 cm short.

use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::Refiner;
use lidarpose_core::RelativePose;
use lidarpose_std::io::cloud::read_cloud;
use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};
use std::path::PathBuf;

#[path = "../../tests/support/prerequisites.rs"]
mod prerequisites;

/// The shared/data/scans file `name`, if it is there.
fn data(name: &str) -> Option<PathBuf> {
    let p = prerequisites::shared_data().join("scans").join(name);
    p.exists().then_some(p)
}

/// A 4 × 4 `T_target_source` (source points into the target frame) from a text file.
fn read_t(path: &PathBuf) -> Matrix4<f64> {
    let v: Vec<f64> = std::fs::read_to_string(path)
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    Matrix4::from_row_slice(&v)
}

#[test]
fn two_real_hdl32e_scans_register_to_the_reference_estimates() {
    let (Some(target), Some(source), Some(fast), Some(small)) = (
        data("251370668.pcd"),
        data("251371071.pcd"),
        data("relative.txt"),
        data("small_gicp_T_target_source.txt"),
    ) else {
        panic!("../shared/data/scans is missing: these real fixtures are required");
    };
    let xyz = |p: &PathBuf| -> Vec<[f32; 3]> {
        read_cloud(p)
            .unwrap()
            .points
            .iter()
            .map(|q| [q[0], q[1], q[2]])
            .collect()
    };
    let mut r = Refiner::with_owned_storage(Sensor::Hdl32e.refine()).unwrap();
    r.prepare(&xyz(&target));
    r.commit();
    r.prepare(&xyz(&source));
    let out = r.refine(&RelativePose::identity());
    println!("{out:?}");
    assert!(out.applied(), "{out:?}");
    // Eq. 1 maps the target (older) frame into the source's: the inverse of T_target_source.
    for (name, t) in [("fast_gicp", read_t(&fast)), ("small_gicp", read_t(&small))] {
        let r_ts = Matrix3::from(t.fixed_view::<3, 3>(0, 0));
        let t_ts = Vector3::from(t.fixed_view::<3, 1>(0, 3));
        let r_ref = r_ts.transpose();
        let t_ref = -(r_ref * t_ts);
        let got_r = out.relative.rotation.matrix().cast::<f64>();
        let dt = (out.relative.translation.cast::<f64>() - t_ref).norm();
        let dr = Rotation3::from_matrix(&(got_r.transpose() * r_ref))
            .angle()
            .to_degrees();
        println!("against {name}: {dt:.4} m, {dr:.4}°");
        assert!(dt < 0.05 && dr < 0.3, "{name}: {dt} m, {dr}°");
    }
}
