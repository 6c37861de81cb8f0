//! Every default of an unset scenario value, declared once. Where the experiments'
//! defaults differ, each experiment has its own constant (the values are those the
//! runs have always used; `scenarios/README.md` documents them).

/// Position loop (drive mode (b)): closed-loop bandwidth, Hz, and damping ratio of the
/// PD gains derived from the motor-side inertia.
pub const SERVO_BANDWIDTH_HZ: f64 = 25.0;
pub const SERVO_DAMPING: f64 = 0.8;

/// Step of the RFCDM's RK4 integration, s.
pub const RFCDM_STEP: f64 = 2.5e-4;

/// Fraction of a trapezoid's duration spent accelerating (and decelerating).
pub const TRAPEZOID_ACCEL_FRACTION: f64 = 0.25;

/// Simulated time after the motion ends, s.
pub mod settle {
    pub const TORQUE_VALIDATION: f64 = 0.3;
    pub const ENERGY_COMPARISON: f64 = 0.2;
    pub const PICK_POINT: f64 = 0.1;
}

/// Simulation-only motor friction.
pub mod friction {
    pub const TORQUE_VALIDATION: bool = false;
    pub const ENERGY_COMPARISON: bool = true;
    pub const PICK_POINT: bool = true;
}

/// Jerk penalty of the full boundary conditions (eq. (12)), N²·m²·s⁴.
pub mod jerk_penalty {
    pub const ENERGY_COMPARISON: f64 = 1e-3;
    pub const PICK_POINT: f64 = 1e-2;
}

/// Basis functions per joint of the direct method.
pub mod basis {
    pub const ENERGY_COMPARISON: usize = 12;
    pub const PICK_POINT: usize = 8;
}

/// Table 2 analogue: trials per trajectory, seed, payload and friction tolerances.
pub mod trials {
    pub const COUNT: usize = 10;
    pub const SEED: u64 = 1;
    pub const PAYLOAD_TOLERANCE: f64 = 0.05;
    pub const FRICTION_TOLERANCE: f64 = 0.3;
}

/// Largest relative difference of J between the direct and indirect methods, %.
pub const MAX_METHOD_DIFFERENCE_PERCENT: f64 = 0.5;

/// Pick-point search: clearance between a pick point and the stack's bounding box, m.
pub const STACK_CLEARANCE: f64 = 0.1;
