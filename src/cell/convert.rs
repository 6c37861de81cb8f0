//! The nalgebra <-> parry/rapier (glam) adapters: poses and points. The description and
//! the kinematics work in nalgebra; parry3d-f64 0.31 and rapier3d-f64 0.36 in glam.
//! The virtual prototype uses these too (one copy).

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::glamx::{DQuat, DVec3};
use parry3d_f64::math::Pose;

/// nalgebra isometry -> parry pose.
pub fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        DVec3::new(t.x, t.y, t.z),
        DQuat::from_xyzw(q.i, q.j, q.k, q.w).normalize(),
    )
}

/// parry pose -> nalgebra isometry.
pub fn to_iso(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

/// nalgebra vector -> glam vector.
pub fn to_vec(v: &Vector3<f64>) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

/// glam vector -> array (m).
pub fn to_array(v: DVec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// glam vector -> nalgebra point.
pub fn to_point(v: DVec3) -> Point3<f64> {
    Point3::new(v.x, v.y, v.z)
}
