//! A simulated sequence in memory: the scans of one scenario, terrain and trajectory, in
//! order, with ground truth in W = L(0). The dataset writer ([`super::sequence`]), the engine
//! tests, the demo and the campaigns all draw their scans from here, so a descent with the
//! same seeds is the same descent everywhere.

use super::scan::{Scan, SimSensor, Simulator};
use super::scenario::{default_sensor, flight, terrain, Scenario};
use super::terrain::Terrain;
use super::trajectory::Trajectory;
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One scenario's terrain, trajectory and sensor.
#[derive(Clone, Debug)]
pub struct Descent {
    /// The terrain.
    pub terrain: Terrain,
    /// The trajectory over it.
    pub trajectory: Trajectory,
    /// The sensor (its default mount).
    pub sensor: SimSensor,
    /// Seeds the scan noise.
    pub noise_seed: u64,
}

/// One simulated frame.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Frame index k.
    pub index: usize,
    /// Stamp, seconds from the start (`k / rate`).
    pub stamp: f64,
    /// The stamp in ns, rounded.
    pub t_ns: u64,
    /// `W_T_L(k)`, W = L(0).
    pub w_t_l: Isometry3<f64>,
    /// The scan (points in the sensor frame).
    pub scan: Scan,
}

impl Descent {
    /// The descent of the dataset's sequence with these seeds (`lidarpose dataset` names it
    /// `<scenario>-t<terrain_seed>-r<r>`, trajectory seed `terrain_seed · 100 + r`).
    pub fn new(scenario: Scenario, terrain_seed: u64, trajectory_seed: u64) -> Option<Descent> {
        let terrain = terrain(scenario, terrain_seed)?;
        let trajectory = flight(scenario, trajectory_seed, &terrain);
        Some(Descent {
            terrain,
            trajectory,
            sensor: default_sensor(scenario),
            noise_seed: trajectory_seed,
        })
    }

    /// Scans in the whole trajectory.
    pub fn frames(&self) -> usize {
        (self.trajectory.duration() * self.sensor.rate_hz()).floor() as usize
    }

    /// The frames in order (see [`frames`]).
    pub fn iter(&self) -> Frames<'_> {
        frames(
            &self.terrain,
            self.sensor.clone(),
            &self.trajectory,
            self.noise_seed,
        )
    }
}

/// The scans of `sensor` (its default mount) flying `trajectory` over `terrain`, in order,
/// stamped `k / rate`. The noise is drawn in sequence from `seed`, so frame k is the same
/// whatever is done with the frames before it.
pub fn frames<'a>(
    terrain: &'a Terrain,
    sensor: SimSensor,
    trajectory: &'a Trajectory,
    seed: u64,
) -> Frames<'a> {
    let mount = sensor.mount();
    let rate = sensor.rate_hz();
    let total = (trajectory.duration() * rate).floor() as usize;
    let sim = Simulator::new(terrain, sensor, mount, true, seed);
    let t_t_l0 = sim.sensor_pose(trajectory, 0.0);
    Frames {
        trajectory,
        sim,
        rate,
        t_t_l0,
        rng: ChaCha8Rng::seed_from_u64(seed),
        next: 0,
        total,
    }
}

/// The frames of a simulated sequence, in order (see [`frames`]).
pub struct Frames<'a> {
    trajectory: &'a Trajectory,
    sim: Simulator<'a>,
    rate: f64,
    t_t_l0: Isometry3<f64>,
    rng: ChaCha8Rng,
    next: usize,
    total: usize,
}

impl Frames<'_> {
    /// `T_T_L(0)`: the first scan's sensor pose in the terrain frame.
    pub fn terrain_t_world(&self) -> Isometry3<f64> {
        self.t_t_l0
    }

    /// `B_T_S`, the sensor's mount.
    pub fn mount(&self) -> Isometry3<f64> {
        self.sim.mount()
    }
}

impl Iterator for Frames<'_> {
    type Item = Frame;

    fn next(&mut self) -> Option<Frame> {
        if self.next >= self.total {
            return None;
        }
        let k = self.next;
        self.next += 1;
        let stamp = k as f64 / self.rate;
        let scan = self.sim.scan(self.trajectory, stamp, &mut self.rng);
        Some(Frame {
            index: k,
            stamp,
            t_ns: (stamp * 1e9).round() as u64,
            w_t_l: self.t_t_l0.inverse() * scan.pose,
            scan,
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.total - self.next;
        (left, Some(left))
    }
}

impl ExactSizeIterator for Frames<'_> {}

impl Frame {
    /// The scan's points, `[x, y, z]` in the sensor frame.
    pub fn xyz(&self) -> Vec<[f32; 3]> {
        self.scan.points.iter().map(|p| p.xyz).collect()
    }
}
