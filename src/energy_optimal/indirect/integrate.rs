//! RK4 integration of the Euler-Lagrange system over one shooting segment, eq. (17),
//! and the segment's sensitivities (end state with respect to start state) by dual
//! numbers seeded on every start component.

use super::rhs::rhs;
use crate::dynamics::scalar::{Scalar, c, re};
use crate::energy_optimal::{PlanError, PlanningModel, Scratch};
use nalgebra::DMatrix;
use num_dual::{Dual, DualSVec64};

/// RK4 over one segment from `x0` (steps of `h`); returns the end state and, if
/// `samples` is given, pushes every intermediate state.
pub(super) fn integrate<S: Scalar, M: PlanningModel>(
    model: &M,
    scr: &mut Scratch<Dual<S>>,
    eps: f64,
    x0: &[S],
    h: f64,
    steps: usize,
    mut samples: Option<&mut Vec<Vec<f64>>>,
) -> Option<Vec<S>> {
    let ns = x0.len();
    let zero = c::<S>(0.0);
    let mut x = x0.to_vec();
    let (mut k1, mut k2, mut k3, mut k4) = (
        vec![zero; ns],
        vec![zero; ns],
        vec![zero; ns],
        vec![zero; ns],
    );
    let mut tmp = vec![zero; ns];
    if let Some(s) = samples.as_deref_mut() {
        s.push(x.iter().map(re).collect());
    }
    for _ in 0..steps {
        if !rhs(model, scr, eps, &x, &mut k1) {
            return None;
        }
        for i in 0..ns {
            tmp[i] = x[i] + k1[i] * (0.5 * h);
        }
        if !rhs(model, scr, eps, &tmp, &mut k2) {
            return None;
        }
        for i in 0..ns {
            tmp[i] = x[i] + k2[i] * (0.5 * h);
        }
        if !rhs(model, scr, eps, &tmp, &mut k3) {
            return None;
        }
        for i in 0..ns {
            tmp[i] = x[i] + k3[i] * h;
        }
        if !rhs(model, scr, eps, &tmp, &mut k4) {
            return None;
        }
        for i in 0..ns {
            x[i] += (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * (h / 6.0);
        }
        if let Some(s) = samples.as_deref_mut() {
            s.push(x.iter().map(re).collect());
        }
    }
    Some(x)
}

/// End state of a segment and its Jacobian with respect to the start state, by dual
/// numbers seeded on every start component.
fn segment_with_sensitivity<M: PlanningModel, const K: usize>(
    model: &M,
    eps: f64,
    x0: &[f64],
    h: f64,
    steps: usize,
) -> Option<(Vec<f64>, DMatrix<f64>)> {
    type D<const K: usize> = DualSVec64<K>;
    let xs: Vec<D<K>> = (0..K)
        .map(|i| D::<K>::from_re(x0[i]).derivative(i))
        .collect();
    let mut scr = model.scratch::<Dual<D<K>>>();
    let end = integrate(model, &mut scr, eps, &xs, h, steps, None)?;
    let mut jac = DMatrix::zeros(K, K);
    for (i, v) in end.iter().enumerate() {
        let d = v.eps.unwrap_generic(nalgebra::Const::<K>, nalgebra::U1);
        for j in 0..K {
            jac[(i, j)] = d[j];
        }
    }
    Some((end.iter().map(|v| v.re).collect(), jac))
}

/// [`segment_with_sensitivity`] for the state sizes of one to three planned joints
/// (`None`: the integration diverged).
pub(super) fn segment_jac<M: PlanningModel>(
    model: &M,
    eps: f64,
    x0: &[f64],
    h: f64,
    steps: usize,
) -> Result<Option<(Vec<f64>, DMatrix<f64>)>, PlanError> {
    Ok(match x0.len() {
        4 => segment_with_sensitivity::<M, 4>(model, eps, x0, h, steps),
        6 => segment_with_sensitivity::<M, 6>(model, eps, x0, h, steps),
        8 => segment_with_sensitivity::<M, 8>(model, eps, x0, h, steps),
        12 => segment_with_sensitivity::<M, 12>(model, eps, x0, h, steps),
        18 => segment_with_sensitivity::<M, 18>(model, eps, x0, h, steps),
        k => {
            return Err(PlanError::BadInput(format!(
                "indirect method: unsupported state size {k} (1, 2 or 3 planned joints)"
            )));
        }
    })
}
