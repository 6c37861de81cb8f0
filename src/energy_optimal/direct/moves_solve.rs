//! [`solve_moves`]: the moves NLP (`moves_nlp`) by the augmented Lagrangian over
//! Levenberg-Marquardt (`lm_al`, J) or over BFGS (`nlp`, the grid energy, or J on request),
//! the rounds of added path check points, the checks of the optimum at every output
//! sample, and the typed failures (method in `moves`).
//!
//! Convergence, as in `grid_solve`: the largest gradient component of the augmented
//! Lagrangian at most [`MovesOptions::gradient_tolerance`] `|f_0|` (BFGS) or
//! [`MovesOptions::lm_gradient_tolerance`] `|f_0|` (Levenberg-Marquardt) per unit
//! variable (`f_0` the objective at the start)
//! and the largest scaled violation (equalities `|h|`, inequalities `max(0, g)`) at most
//! [`GRID_CONSTRAINT_TOLERANCE`].

use super::basis::{BasisTrajectory, basis_at};
use super::grid_fit::GridNlp;
use super::grid_solve::{GRID_CONSTRAINT_TOLERANCE, gauss_newton_inverse};
use super::lm_al::{LmAlOptions, minimise_lm};
use super::moves::{MovesMethod, MovesObjective, MovesOptions, MovesPlan, MovesProblem};
use super::moves_nlp::{MovesNlp, VerticalEnd};
use super::nlp::{Nlp, NlpFailure, NlpOptions, NlpSolution, minimise};
use super::residuals::{Fit, Scratches};
use crate::energy_optimal::path::Segment;
use crate::energy_optimal::{PlanError, PlanningModel, Solution, check_problem, limit_check};
use crate::trajectory::Poly7;

const METHOD: &str = "direct (palletizing moves)";

/// Check the moves-specific inputs.
fn check_moves<M: PlanningModel>(p: &MovesProblem<M>, opt: &MovesOptions) -> Result<(), PlanError> {
    check_problem(&p.base)?;
    let bad = |m: String| Err(PlanError::BadInput(m));
    let n = p.base.model.n();
    if p.limits.len() != n {
        return bad(format!(
            "{} joint limits for {n} planned joints",
            p.limits.len()
        ));
    }
    for (name, v) in [("lift", p.lift), ("approach", p.approach)] {
        if !(v.is_finite() && v > 0.0) {
            return bad(format!("{name} height {v} m must be positive"));
        }
    }
    let g = opt.min_gap;
    if !(g.is_finite() && g > 0.0 && 3.0 * g < 1.0) {
        return bad(format!("min_gap {g} must be in (0, 1/3)"));
    }
    if opt.vertical_nodes == 0 || !(opt.vertical_scale.is_finite() && opt.vertical_scale > 0.0) {
        return bad("at least one vertical node and a positive vertical scale".into());
    }
    if !(opt.path_tolerance.is_finite() && opt.path_tolerance >= 0.0) {
        return bad(format!(
            "path tolerance {} must be >= 0",
            opt.path_tolerance
        ));
    }
    if opt.direct.basis < 1 || opt.direct.quadrature < 4 {
        return bad("direct method: basis >= 1 and quadrature >= 4".into());
    }
    Ok(())
}

/// The NLP of a problem at its initial check points.
pub(super) fn build<'a, 'f, M: PlanningModel>(
    p: &'f MovesProblem<'a, M>,
    fit: &'f Fit<'a, M>,
    poly7: Poly7,
    opt: &MovesOptions,
) -> MovesNlp<'a, 'f, M> {
    let model = p.base.model;
    let grid = GridNlp {
        fit,
        traj: BasisTrajectory {
            poly7,
            coeffs: vec![0.0; fit.np],
            nb: fit.nb,
            m: fit.m,
        },
        grid: p.grid,
        limits: p.limits.clone(),
        scr: Scratches {
            dual: model.scratch::<num_dual::Dual64>(),
            f: model.scratch::<f64>(),
        },
        st: vec![[0.0; 4]; fit.n],
        jerk: fit.eps,
        evaluations: 0,
    };
    let k = opt.vertical_nodes;
    let end = |theta: &[f64], height| VerticalEnd {
        point: p.tool.tool_point(theta, None),
        height,
    };
    let mut nlp = MovesNlp {
        grid,
        objective: p.objective,
        tool: p.tool,
        path: p.path,
        sigma: (1..=k).map(|i| i as f64 / k as f64).collect(),
        ends: [end(&p.base.start, p.lift), end(&p.base.goal, p.approach)],
        scale: opt.vertical_scale,
        min_gap: opt.min_gap,
        checks: Vec::new(),
        check_basis: Vec::new(),
        evaluations: 0,
    };
    if p.path.is_some() {
        for i in 0..opt.check_points {
            nlp.add_check((i as f64 + 0.5) / opt.check_points as f64);
        }
    }
    nlp
}

/// The NLP's options at the start x0: tolerances and penalty from the objective there,
/// the Gauss-Newton preconditioner with the mean of its diagonal for s_l and s_a.
fn nlp_options<M: PlanningModel>(
    nlp: &mut MovesNlp<'_, '_, M>,
    x0: &[f64],
    opt: &MovesOptions,
) -> NlpOptions {
    let np = nlp.np();
    let mut g0 = vec![0.0; np + 2];
    let f0 = nlp.objective(x0, &mut g0).abs().max(1.0);
    nlp.set(x0);
    let gn = gauss_newton_inverse(nlp.grid.fit, &nlp.grid.traj, nlp.grid.fit.model);
    let h0 = gn.map(|h| {
        let n = np + 2;
        let mean = (0..np).map(|i| h[i * np + i]).sum::<f64>() / np as f64;
        let mut out = vec![0.0; n * n];
        for i in 0..np {
            out[i * n..i * n + np].copy_from_slice(&h[i * np..(i + 1) * np]);
        }
        out[np * n + np] = mean;
        out[(np + 1) * n + np + 1] = mean;
        out
    });
    NlpOptions {
        gradient_tolerance: opt.gradient_tolerance * f0,
        constraint_tolerance: GRID_CONSTRAINT_TOLERANCE,
        max_inner: opt.max_inner,
        max_outer: opt.max_outer,
        max_first_step: 0.05,
        rho0: 10.0 * f0,
        initial_inverse_hessian: h0,
    }
}

/// Whether the solve runs Levenberg-Marquardt (`MovesMethod`).
fn use_lm<M: PlanningModel>(p: &MovesProblem<M>, opt: &MovesOptions) -> Result<bool, PlanError> {
    match (opt.method, p.objective) {
        (MovesMethod::Bfgs, _) | (MovesMethod::Auto, MovesObjective::GridEnergy) => Ok(false),
        (_, MovesObjective::J) => Ok(true),
        (MovesMethod::LevenbergMarquardt, MovesObjective::GridEnergy) => Err(PlanError::BadInput(
            "the grid-energy objective is not a sum of squares: Levenberg-Marquardt solves J only"
                .into(),
        )),
    }
}

/// Levenberg-Marquardt's options: the penalty and the constraint tolerance of the BFGS
/// route, its own gradient tolerance, s_l and s_a kept in [0, 1] (outside it the basis,
/// a polynomial of degree 3 + 2 basis, grows without bound). The initial damping 1e-3
/// also for warm starts (measured: 1e-6 from the point-to-point optimum took 515 and 500
/// iterations at basis 10 and 12 on the Fig. 6 task, 1e-3 took 104 and 469).
fn lm_options(nopt: &NlpOptions, opt: &MovesOptions, np: usize) -> LmAlOptions {
    let f0 = nopt.rho0 / 10.0;
    LmAlOptions {
        gradient_tolerance: opt.lm_gradient_tolerance * f0,
        constraint_tolerance: nopt.constraint_tolerance,
        max_inner: opt.max_inner,
        max_outer: opt.max_outer,
        rho0: nopt.rho0,
        lambda0: 1e-3,
        bounds: vec![(np, 0.0, 1.0), (np + 1, 0.0, 1.0)],
    }
}

/// A path value at an output sample.
#[derive(Debug, Clone, Copy)]
struct Sample {
    u: f64,
    g: f64,
}

/// The path constraint at every interior output sample of the current coefficients:
/// the worst sample of every run of consecutive samples above the tolerance, and the
/// largest value overall (None without a path constraint).
fn dense_path<M: PlanningModel>(
    nlp: &mut MovesNlp<'_, '_, M>,
    x: &[f64],
    opt: &MovesOptions,
) -> (Vec<Sample>, Option<Sample>) {
    let Some(pc) = nlp.path else {
        return (Vec::new(), None);
    };
    nlp.set(x);
    let np = nlp.np();
    let steps = output_steps(nlp.grid.fit.tt, opt.direct.output_dt);
    let mut runs = Vec::new();
    let mut current: Option<Sample> = None;
    let mut worst: Option<Sample> = None;
    for i in 1..steps {
        let u = i as f64 / steps as f64;
        let th = nlp.theta_at(u);
        let g = pc.value(Segment::at(u, x[np], x[np + 1]), &th, None);
        let here = Sample { u, g };
        if worst.is_none_or(|w| g > w.g || w.g.is_nan()) {
            worst = Some(here);
        }
        if g > opt.path_tolerance || g.is_nan() {
            if current.is_none_or(|c| g > c.g) {
                current = Some(here);
            }
        } else if let Some(c) = current.take() {
            runs.push(c);
        }
    }
    runs.extend(current);
    (runs, worst)
}

fn output_steps(tt: f64, dt: f64) -> usize {
    (tt / dt).round().max(1.0) as usize
}

/// The typed failure of a path sample.
fn path_error<M: PlanningModel>(nlp: &mut MovesNlp<'_, '_, M>, x: &[f64], s: Sample) -> PlanError {
    let np = nlp.np();
    let seg = Segment::at(s.u, x[np], x[np + 1]);
    let th = nlp.theta_at(s.u);
    let what = nlp.path.map(|pc| pc.describe(seg, &th)).unwrap_or_default();
    PlanError::PathInfeasible {
        time: s.u * nlp.grid.fit.tt,
        segment: seg,
        value: s.g,
        what,
    }
}

/// An NLP failure as the plan error: interrupted; the path constraint violated at the
/// last iterate's output samples; a drive limit violated at its check points
/// ([`limit_error`]); else no convergence.
fn failure<M: PlanningModel>(
    nlp: &mut MovesNlp<'_, '_, M>,
    f: NlpFailure,
    iterations: usize,
    opt: &MovesOptions,
) -> PlanError {
    let iterations = iterations + f.iterations;
    if f.interrupted {
        return PlanError::Interrupted {
            method: METHOD,
            iterations,
        };
    }
    if f.last.len() == nlp.np() + 2 && !f.not_finite {
        let (_, worst) = dense_path(nlp, &f.last, opt);
        if let Some(w) = worst.filter(|w| w.g > opt.path_tolerance) {
            return path_error(nlp, &f.last, w);
        }
        if let Some(e) = limit_error(nlp, &f.last) {
            return e;
        }
    }
    PlanError::NlpNoConvergence {
        method: METHOD,
        iterations,
        gradient: f.gradient,
        violation: f.violation,
    }
}

/// The drive limit the last iterate `x` of a failed solve violates most (scaled, at
/// the check points, by more than [`GRID_CONSTRAINT_TOLERANCE`]): the peak torque or the
/// torque-speed line as [`PlanError::LimitsInfeasible`] (motor side, with the friction
/// estimate of the limit rows; for the line, `limit` is the line's torque at that
/// speed), the link speed as [`PlanError::SpeedInfeasible`]; None when every limit row
/// holds (the failure is then the vertical rows' or the solver's).
fn limit_error<M: PlanningModel>(nlp: &mut MovesNlp<'_, '_, M>, x: &[f64]) -> Option<PlanError> {
    let np = nlp.np();
    let n = nlp.grid.fit.n;
    let mut g = vec![0.0; Nlp::m(&nlp.grid)];
    Nlp::constraints(&mut nlp.grid, &x[..np], &mut g);
    nlp.set(x);
    // rows (k * n + i) * 3 + kind: kind 0 |T_m| / peak - 1, 1 the torque-speed line,
    // 2 |dq| / speed - 1 (`GridNlp`)
    let (r, v) = (g.iter().copied().enumerate())
        .filter(|(_, v)| *v > GRID_CONSTRAINT_TOLERANCE)
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let (i, kind) = ((r / 3) % n, r % 3);
    let l = nlp.grid.limits[i];
    let joint = i + 1;
    Some(match kind {
        2 => PlanError::SpeedInfeasible {
            joint,
            needed: (1.0 + v) * l.speed,
            limit: l.speed,
        },
        _ => {
            // |T_m| at that check point, from its peak row
            let needed = (1.0 + g[r - kind]) * l.peak;
            PlanError::LimitsInfeasible {
                joint,
                needed,
                limit: if kind == 0 {
                    l.peak
                } else {
                    needed - v * l.peak
                },
            }
        }
    })
}

/// Plan a palletizing task (module doc of `moves`). `warm`: coefficients, optionally
/// followed by s_l and s_a.
pub fn solve_moves<M: PlanningModel>(
    p: &MovesProblem<M>,
    opt: &MovesOptions,
    warm: Option<&[f64]>,
) -> Result<MovesPlan, PlanError> {
    check_moves(p, opt)?;
    let (fit, poly7) = Fit::new(&p.base, &opt.direct)?;
    let tt = p.base.duration;
    if let Some(pc) = p.path {
        for (u, seg, th) in [
            (0.0, Segment::Lift, &p.base.start),
            (1.0, Segment::Approach, &p.base.goal),
        ] {
            let g = pc.value(seg, th, None);
            if !(g <= opt.path_tolerance) {
                return Err(PlanError::PathInfeasible {
                    time: u * tt,
                    segment: seg,
                    value: g,
                    what: pc.describe(seg, th),
                });
            }
        }
    }
    let mut nlp = build(p, &fit, poly7, opt);
    let np = fit.np;
    let mut x = vec![0.0; np + 2];
    (x[np], x[np + 1]) = opt.initial_segments;
    if let Some(w) = warm {
        if w.len() == np || w.len() == np + 2 {
            x[..w.len()].copy_from_slice(w);
        }
    }
    let nopt = nlp_options(&mut nlp, &x, opt);
    let lm = use_lm(p, opt)?.then(|| lm_options(&nopt, opt, np));
    let mut iterations = 0;
    for round in 0..=opt.max_rounds {
        let s = match &lm {
            Some(l) => minimise_lm(&mut nlp, &x, l),
            None => minimise(&mut nlp, &x, &nopt),
        }
        .map_err(|f| failure(&mut nlp, f, iterations, opt))?;
        iterations += s.iterations;
        x = s.x.clone();
        let (runs, worst) = dense_path(&mut nlp, &x, opt);
        if runs.is_empty() {
            return Ok(plan(
                &mut nlp,
                p,
                opt,
                s,
                iterations,
                round + 1,
                worst.map(|w| w.g),
            ));
        }
        if round == opt.max_rounds {
            let w = worst.expect("a violated sample");
            return Err(path_error(&mut nlp, &x, w));
        }
        for r in runs {
            nlp.add_check(r.u);
        }
    }
    unreachable!("the last round returns")
}

/// The plan of a converged solve: sampled, with its checks.
fn plan<M: PlanningModel>(
    nlp: &mut MovesNlp<'_, '_, M>,
    p: &MovesProblem<M>,
    opt: &MovesOptions,
    s: NlpSolution,
    iterations: usize,
    solves: usize,
    path_max: Option<f64>,
) -> MovesPlan {
    let x = &s.x;
    let np = nlp.np();
    nlp.set(x);
    let model = p.base.model;
    let tt = p.base.duration;
    let j = nlp.grid.j();
    let grid_energy = (p.objective == MovesObjective::GridEnergy).then(|| nlp.grid_energy(x));
    nlp.set(x);
    let traj = nlp.grid.traj.clone();
    let sampled = traj.sample("moves_optimal_direct", opt.direct.output_dt);
    let peaks = Some(p.limits.iter().map(|l| l.peak).collect());
    let (peak, met, violation) = limit_check(model, &sampled, &peaks);
    let (s_l, s_a) = (x[np], x[np + 1]);
    let (vertical_deviation, height_error) = vertical_checks(nlp, p, opt, s_l, s_a);
    MovesPlan {
        solution: Solution {
            method: METHOD,
            boundary: p.base.boundary,
            trajectory: sampled,
            j,
            objective: s.f,
            iterations,
            boundary_residual: boundary_residual(&traj, &p.base.start, &p.base.goal),
            max_abs_tm: peak,
            limits_met: met,
            limit_violation: violation,
            solver_residual: s.gradient,
        },
        coeffs: x[..np].to_vec(),
        traj,
        objective: p.objective,
        s_lift: s_l,
        s_approach: s_a,
        t_lift: s_l * tt,
        t_approach: s_a * tt,
        j,
        grid_energy,
        vertical_deviation,
        height_error,
        path_max,
        violation: s.violation,
        evaluations: nlp.evaluations,
        solves,
        check_points: nlp.checks.len(),
    }
}

/// Largest horizontal deviation of the tool over the output samples within the lift and
/// the approach, and the height errors at s_l and s_a, m.
fn vertical_checks<M: PlanningModel>(
    nlp: &mut MovesNlp<'_, '_, M>,
    p: &MovesProblem<M>,
    opt: &MovesOptions,
    s_l: f64,
    s_a: f64,
) -> ([f64; 2], [f64; 2]) {
    let steps = output_steps(p.base.duration, opt.direct.output_dt);
    let ends = nlp.ends;
    let mut dev = [0.0f64; 2];
    for i in 0..=steps {
        let u = i as f64 / steps as f64;
        let e = match Segment::at(u, s_l, s_a) {
            Segment::Lift => 0,
            Segment::Approach => 1,
            Segment::Transfer => continue,
        };
        let th = nlp.theta_at(u);
        let q = p.tool.tool_point(&th, None);
        let d = (q[0] - ends[e].point[0]).hypot(q[1] - ends[e].point[1]);
        dev[e] = dev[e].max(d);
    }
    let mut height = [0.0; 2];
    for (e, s) in [(0, s_l), (1, s_a)] {
        let th = nlp.theta_at(s);
        let z = p.tool.tool_point(&th, None)[2];
        height[e] = (z - ends[e].point[2] - ends[e].height).abs();
    }
    (dev, height)
}

/// Largest violation of the boundary conditions (rad, rad/s, rad/s²).
fn boundary_residual(traj: &BasisTrajectory, start: &[f64], goal: &[f64]) -> f64 {
    let n = start.len();
    let mut st = vec![[0.0; 4]; n];
    let mut r: f64 = 0.0;
    for (u, target) in [(0.0, start), (1.0, goal)] {
        traj.state_with(u, &basis_at(traj.nb, traj.m, u), &mut st);
        for i in 0..n {
            r = r.max((st[i][0] - target[i]).abs()).max(st[i][1].abs());
            if traj.m == 3 {
                r = r.max(st[i][2].abs());
            }
        }
    }
    r
}
