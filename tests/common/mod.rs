//! Shared helpers of the integration tests: paths of the shipped files.
#![allow(dead_code)]

pub mod fig6_moves;
pub mod moves_stop;
pub mod mutate;
pub mod rrd;
pub mod search_context;
pub mod search_scenario;

use palletizer_energy::description::{Description, LoopSidecar};
use palletizer_energy::drives::Drives;
use std::path::PathBuf;

pub fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

pub fn palletizer() -> Description {
    Description::from_file(repo("robots/palletizer.urdf")).expect("shipped URDF loads")
}

pub fn loops(desc: &Description) -> LoopSidecar {
    LoopSidecar::from_file(&repo("robots/palletizer.loops.toml"), desc)
        .expect("shipped sidecar loads")
}

pub fn drives(desc: &Description) -> Drives {
    Drives::from_file(&repo("robots/palletizer.drives.toml"), desc).expect("shipped drives load")
}

/// Random configuration within the joint limits and the combined limit (rejection).
pub fn random_config(rng: &mut palletizer_energy::rng::SplitMix64, desc: &Description) -> [f64; 4] {
    loop {
        let mut th = [0.0; 4];
        for k in 0..4 {
            let j = &desc.joints[desc.active[k]];
            th[k] = rng.range(j.lower, j.upper);
        }
        let d = th[2] - th[1];
        if (45f64.to_radians()..=180f64.to_radians()).contains(&d) {
            return th;
        }
    }
}

/// The planner's core on `desc`: the URDF RNEA in its exact closed form.
pub fn planning_core(desc: &Description) -> palletizer_energy::dynamics::core::RigidCore {
    use palletizer_energy::dynamics::core::{CoreKind, RigidCore};
    use palletizer_energy::dynamics::rnea::Rdm;
    RigidCore::new(CoreKind::Urdf, Rdm::new(desc).unwrap())
        .unwrap()
        .reduced()
        .unwrap()
}
