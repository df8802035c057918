//! tf2_msgs/msg/TFMessage round trip, and its place in the sequence MCAP.

use lidarpose_std::io::ros2::{TfMessage, TransformStampedMsg};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

#[test]
fn tf_message_round_trips_and_rejects_garbage() {
    let t = |k: u64| TransformStampedMsg {
        stamp_ns: 1_500_000_000 + k,
        frame_id: "world".into(),
        child_frame_id: format!("lidar{k}"),
        transform: Isometry3::from_parts(
            Translation3::new(1.0 + k as f64, -2.0, 3.5),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3 * k as f64),
        ),
    };
    let msg = TfMessage {
        transforms: vec![t(0), t(1), t(2)],
    };
    let bytes = msg.encode().unwrap();
    assert_eq!(TfMessage::decode(&bytes).unwrap(), msg);
    assert!(
        TfMessage::decode(&bytes[..bytes.len() - 9]).is_err(),
        "truncated"
    );
    let empty = TfMessage::default().encode().unwrap();
    assert_eq!(TfMessage::decode(&empty).unwrap().transforms.len(), 0);
    let mut bad = t(0);
    bad.transform.translation.x = f64::NAN;
    assert!(TfMessage {
        transforms: vec![bad]
    }
    .encode()
    .is_err());
}
