//! What each Fig. 4 comparison is: what the compared model shares with the virtual
//! prototype, so that a report never presents a self-check as a validation. The
//! prototype is the URDF's rigid bodies with the reducer springs and rotors of
//! eq. (7)-(8), integrated by rapier (plus the drive file's motor friction when on).

use super::config::ModelKind;
use crate::dynamics::core::CoreKind;
use serde::Serialize;

/// The kind of a comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Comparison {
    /// The prototype's own model (RFCDM on the URDF core), integrated differently: the
    /// agreement checks the integration, not the physics.
    SelfCheck,
    /// The RFCDM on the paper's published rigid model: differs from the prototype by the
    /// rigid core (the paper's RFCDM against its ADAMS model).
    PaperAnalogue,
    /// A rigid model: lacks the reducer compliance and the rotor dynamics the prototype
    /// has (on the URDF core: the prototype's rigid limit; on the paper's core: the
    /// paper's RDM against ADAMS).
    Rigid,
}

impl Comparison {
    pub fn of(kind: ModelKind, core: CoreKind) -> Self {
        match (kind, core) {
            (ModelKind::Rfcdm, CoreKind::Urdf) => Comparison::SelfCheck,
            (ModelKind::Rfcdm, CoreKind::Paper) => Comparison::PaperAnalogue,
            (ModelKind::Rdm, _) => Comparison::Rigid,
        }
    }

    /// One line for the report: what the model shares with the prototype (`friction`:
    /// the prototype's motor friction is on; `position_loop`: its motors ran the position
    /// loop, and the RFCDM followed their measured angles).
    pub fn shares(self, core: CoreKind, friction: bool, position_loop: bool) -> String {
        // motor friction acts before the measured motor angles an RFCDM follows in the
        // position loop, so it does not enter that comparison
        let follows = position_loop && self != Comparison::Rigid;
        let friction = if friction && !follows {
            "; the prototype adds the motor friction the model lacks"
        } else {
            ""
        };
        let driven = match (position_loop, self) {
            (false, _) => "",
            (true, Comparison::Rigid) => {
                "; evaluated on the plan, while the prototype's position loop (with saturation) tracks it with its own error"
            }
            (true, _) => {
                "; its motors follow the prototype's measured motor angles (position loop)"
            }
        };
        let text = match (self, core) {
            (Comparison::SelfCheck, _) => {
                "SELF-CHECK: the prototype's own model (same URDF bodies, same reducers and rotors), integrated by RK4 instead of rapier; agreement checks the integration, not the physics"
            }
            (Comparison::PaperAnalogue, _) => {
                "the paper's analogue: the published rigid model with the prototype's reducers and rotors; differs by the rigid core only"
            }
            (Comparison::Rigid, CoreKind::Urdf) => {
                "rigid limit of the prototype: same URDF bodies, no reducer compliance, rotors rigidly geared"
            }
            (Comparison::Rigid, CoreKind::Paper) => {
                "the paper's RDM analogue: the published rigid model, no reducer compliance"
            }
        };
        format!("{text}{friction}{driven}")
    }
}
