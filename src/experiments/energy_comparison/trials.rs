//! The Table 2 analogue: the energy-optimal, the polynomial and the grid-optimal
//! trajectory played again in a perturbed prototype (payload mass and friction drawn
//! uniformly, seeded), while the planner and the servo's feedforward keep the nominal
//! model (the planner never sees the perturbed friction).

use super::Trial;
use super::config::TrialsSection;
use crate::drives::DriveSpec;
use crate::dynamics::rnea::Rdm;
use crate::experiments::config::{Feedforward, Robot, value_or};
use crate::experiments::defaults::trials as default;
use crate::experiments::playback::play_servo;
use crate::experiments::{Progress, RunError};
use crate::rng::SplitMix64;
use crate::trajectory::Trajectory;
use crate::virtual_prototype::VpmSettings;

/// The trials' settings.
pub struct TrialSettings {
    pub count: usize,
    pub seed: u64,
    pub payload_tolerance: f64,
    pub friction_tolerance: f64,
}

impl TrialSettings {
    pub fn from_section(t: Option<&TrialsSection>) -> Self {
        let t = t.cloned().unwrap_or_default();
        TrialSettings {
            count: t
                .count
                .as_ref()
                .map(|v| *v.get_ref() as usize)
                .unwrap_or(default::COUNT),
            seed: t.seed.unwrap_or(default::SEED),
            payload_tolerance: value_or(&t.payload_tolerance, default::PAYLOAD_TOLERANCE),
            friction_tolerance: value_or(&t.friction_tolerance, default::FRICTION_TOLERANCE),
        }
    }
}

/// The prototype the trials play in.
pub struct Bench<'a> {
    pub robot: &'a Robot,
    pub nominal: &'a Rdm,
    pub settings: &'a VpmSettings,
    pub settle: f64,
    /// The position loop's feedforward.
    pub feedforward: Feedforward,
}

/// Run the trials of `[optimal, poly7, grid_optimal]`; grid energy under `policy`.
pub fn run(
    s: &TrialSettings,
    bench: &Bench,
    plans: [&dyn Trajectory; 3],
    policy: crate::drives::Regeneration,
    progress: &dyn Progress,
) -> Result<Vec<Trial>, RunError> {
    let [optimal, poly7, grid_optimal] = plans;
    let robot = bench.robot;
    let mut rng = SplitMix64::new(s.seed);
    let mut trials = Vec::new();
    for i in 0..s.count {
        progress.stage(&format!("trial {}/{}", i + 1, s.count));
        if progress.stopped() {
            return Err(RunError::Interrupted);
        }
        let ptol = s.payload_tolerance;
        let ftol = s.friction_tolerance;
        let mass = robot.payload_mass * (1.0 + rng.range(-ptol, ptol));
        let fscale = 1.0 + rng.range(-ftol, ftol);
        let mut desc = robot.desc.clone();
        desc.set_link_mass(&robot.payload_link, mass)
            .map_err(|e| RunError::Model(e.to_string()))?;
        let dr = robot
            .drives
            .map(|d| DriveSpec {
                friction_viscous: d.friction_viscous * fscale,
                friction_coulomb: d.friction_coulomb * fscale,
                ..d.clone()
            })
            .map_err(|e| RunError::Model(format!("trial {}: {e}", i + 1)))?;
        let play = |plan: &dyn Trajectory| {
            play_servo(
                plan,
                &desc,
                &dr,
                bench.nominal,
                &robot.drives,
                bench.settings,
                bench.settle,
                bench.feedforward,
            )
        };
        let ro = play(optimal)?;
        let rp = play(poly7)?;
        let rg = play(grid_optimal)?;
        let grid = |r: &crate::virtual_prototype::VpmRecord| r.summary.energy.under(policy).grid;
        trials.push(Trial {
            payload_mass_kg: mass,
            friction_scale: fscale,
            optimal_e_grid: grid(&ro),
            poly7_e_grid: grid(&rp),
            grid_optimal_e_grid: grid(&rg),
            optimal_ea_signed: ro.summary.energy_signed,
            optimal_ea_positive: ro.summary.energy_positive,
            poly7_ea_signed: rp.summary.energy_signed,
            poly7_ea_positive: rp.summary.energy_positive,
        });
    }
    Ok(trials)
}
