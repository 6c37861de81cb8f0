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

use super::basis::gauss_legendre;
use super::grid_solve::GRID_CONSTRAINT_TOLERANCE;
use super::lm_al::{LeastSquares, LmAlOptions, minimise_lm};
use super::moves::{MovesMethod, MovesObjective, MovesOptions, MovesPlan, MovesProblem};
use super::moves_nlp::MovesNlp;
use super::moves_piecewise::{EXTRA, Frame, PiecewiseTrajectory, Where};
use super::nlp::{Nlp, NlpFailure, NlpOptions, NlpSolution, minimise};
use crate::energy_optimal::path::Segment;
use crate::energy_optimal::{PlanError, PlanningModel, Solution, check_problem, limit_check};
use nalgebra::DMatrix;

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
    // the grid objective models the planned joints, or those and the model's dependent
    // joints (`GridModel::of_model`), as `grid_fit`
    let nd = p.base.model.dependents();
    if p.grid.joints() != n && p.grid.joints() != n + nd {
        return bad(format!(
            "a grid model of {} joints for {n} planned and {nd} dependent joints (it models the planned joints, or those and the dependent ones)",
            p.grid.joints()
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
    let (s_l, s_a) = opt.initial_segments;
    if !(s_l >= g && s_a - s_l >= g && 1.0 - s_a >= g) {
        return bad(format!(
            "initial segments ({s_l}, {s_a}) must be at least min_gap {g} apart in (0, 1)"
        ));
    }
    if opt.vertical_quadrature < 2 {
        return bad("at least two quadrature points per vertical piece".into());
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

/// `count` midpoints of [0, 1] in piece `seg`.
fn spread(seg: Segment, count: usize, nb: usize) -> Vec<Where> {
    (0..count)
        .map(|i| Where::new(seg, (i as f64 + 0.5) / count as f64, nb))
        .collect()
}

/// A quarter of `count` in each vertical piece, the rest in the transfer.
fn spread_pieces(count: usize, nb: usize) -> Vec<Where> {
    let v = count.div_ceil(4).max(1);
    let mut out = spread(Segment::Lift, v, nb);
    out.extend(spread(
        Segment::Transfer,
        count.saturating_sub(2 * v).max(1),
        nb,
    ));
    out.extend(spread(Segment::Approach, v, nb));
    out
}

/// The NLP of a problem at its initial check points; a bad input when the fixed ends
/// are not the closed-form IK's solutions of their tool points (the vertical pieces
/// start and end there).
pub(super) fn build<'f, M: PlanningModel>(
    p: &'f MovesProblem<'f, M>,
    opt: &MovesOptions,
) -> Result<MovesNlp<'f, M>, PlanError> {
    let model = p.base.model;
    let n = model.n();
    let nb = opt.direct.basis;
    let points = [
        p.tool.tool_point(&p.base.start, None),
        p.tool.tool_point(&p.base.goal, None),
    ];
    let mut st = vec![[0.0; 4]; n];
    for (k, (what, th)) in [("pick", &p.base.start), ("place", &p.base.goal)]
        .into_iter()
        .enumerate()
    {
        let ok = p.tool.vertical_state(points[k], [0.0; 4], &mut st);
        let off = (0..n).map(|i| (st[i][0] - th[i]).abs()).fold(0.0, f64::max);
        if !ok || !(off < 1e-9) {
            return Err(PlanError::BadInput(format!(
                "the {what} configuration is not the closed-form IK's solution of its tool point (largest difference {off:.3e} rad)"
            )));
        }
    }
    let frame = Frame {
        n,
        nb,
        tt: p.base.duration,
        points,
        heights: [p.lift, p.approach],
        min_piece: 0.25 * opt.min_gap,
    };
    let mut quad = Vec::new();
    for (seg, count) in [
        (Segment::Lift, opt.vertical_quadrature),
        (Segment::Transfer, opt.direct.quadrature),
        (Segment::Approach, opt.vertical_quadrature),
    ] {
        let (x, w) = gauss_legendre(count);
        quad.extend((x.into_iter().zip(w)).map(|(xi, wi)| (Where::new(seg, xi, nb), wi)));
    }
    Ok(MovesNlp {
        model,
        frame,
        tool: p.tool,
        path: p.path,
        grid: p.grid,
        limits: p.limits.clone(),
        objective: p.objective,
        eps: p.base.boundary.jerk_penalty(),
        min_gap: opt.min_gap,
        quad,
        limit_points: spread_pieces(opt.direct.limit_points, nb),
        checks: match p.path {
            Some(_) => spread_pieces(opt.check_points, nb),
            None => Vec::new(),
        },
        dual: model.scratch::<num_dual::Dual64>(),
        scr: model.scratch::<f64>(),
        evaluations: 0,
    })
}

/// The NLP's options at the start x0: tolerances and penalty from the objective there,
/// BFGS's preconditioner the inverse Gauss-Newton matrix of J's rows (with a ridge of
/// 1e-9 of its mean diagonal).
fn nlp_options<M: PlanningModel>(
    nlp: &mut MovesNlp<'_, M>,
    x0: &[f64],
    opt: &MovesOptions,
) -> NlpOptions {
    let n = nlp.n();
    let mut g0 = vec![0.0; n];
    let f0 = nlp.objective(x0, &mut g0).abs().max(1.0);
    let k = nlp.rows();
    let mut r = vec![0.0; k];
    let mut a = DMatrix::zeros(k, n);
    nlp.residuals(x0, &mut r, Some(&mut a));
    let mut ata = a.transpose() * &a;
    let ridge = 1e-9 * ata.trace() / n as f64;
    for i in 0..n {
        ata[(i, i)] += ridge;
    }
    let h0 = ata
        .cholesky()
        .map(|c| c.inverse().iter().copied().collect());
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
/// route, its own gradient tolerance, the trial s_l in [g/2, 1 - g] and s_a in
/// [g, 1 - g/2] (`g` the minimum gap; the rows hold them at least g apart at the
/// optimum). Initial damping 1e-3.
fn lm_options(nopt: &NlpOptions, opt: &MovesOptions, np: usize) -> LmAlOptions {
    let f0 = nopt.rho0 / 10.0;
    let g = opt.min_gap;
    LmAlOptions {
        gradient_tolerance: opt.lm_gradient_tolerance * f0,
        constraint_tolerance: nopt.constraint_tolerance,
        max_inner: opt.max_inner,
        max_outer: opt.max_outer,
        rho0: nopt.rho0,
        lambda0: 1e-3,
        bounds: vec![(np, 0.5 * g, 1.0 - g), (np + 1, g, 1.0 - 0.5 * g)],
    }
}

/// A path value at an output sample.
#[derive(Debug, Clone, Copy)]
struct Sample {
    u: f64,
    g: f64,
}

/// The joints at global normalised time u of x (NaN where undefined).
fn theta_at<M: PlanningModel>(nlp: &MovesNlp<'_, M>, x: &[f64], u: f64) -> Vec<f64> {
    let n = nlp.frame.n;
    let mut st = vec![[f64::NAN; 4]; n];
    if let Some(s) = nlp.shape(x)
        && s.state_at(nlp.tool, u, &mut st)
    {
        return st.iter().map(|v| v[0]).collect();
    }
    vec![f64::NAN; n]
}

/// The path constraint at every interior output sample of x: the worst sample of every
/// run of consecutive samples above the tolerance, and the largest value overall (None
/// without a path constraint).
fn dense_path<M: PlanningModel>(
    nlp: &MovesNlp<'_, M>,
    x: &[f64],
    opt: &MovesOptions,
) -> (Vec<Sample>, Option<Sample>) {
    let Some(pc) = nlp.path else {
        return (Vec::new(), None);
    };
    let np = nlp.np();
    let steps = output_steps(nlp.frame.tt, opt.direct.output_dt);
    let mut runs = Vec::new();
    let mut current: Option<Sample> = None;
    let mut worst: Option<Sample> = None;
    for i in 1..steps {
        let u = i as f64 / steps as f64;
        let th = theta_at(nlp, x, u);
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
fn path_error<M: PlanningModel>(nlp: &MovesNlp<'_, M>, x: &[f64], s: Sample) -> PlanError {
    let np = nlp.np();
    let seg = Segment::at(s.u, x[np], x[np + 1]);
    let th = theta_at(nlp, x, s.u);
    let what = nlp.path.map(|pc| pc.describe(seg, &th)).unwrap_or_default();
    PlanError::PathInfeasible {
        time: s.u * nlp.frame.tt,
        segment: seg,
        value: s.g,
        what,
    }
}

/// An NLP failure as the plan error: interrupted; the path constraint violated at the
/// last iterate's output samples; a drive limit violated at its check points
/// ([`limit_error`]); else no convergence.
fn failure<M: PlanningModel>(
    nlp: &mut MovesNlp<'_, M>,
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
    if f.last.len() == nlp.n() && !f.not_finite && nlp.shape(&f.last).is_some() {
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
/// holds.
fn limit_error<M: PlanningModel>(nlp: &mut MovesNlp<'_, M>, x: &[f64]) -> Option<PlanError> {
    let n = nlp.frame.n;
    let mut g = vec![0.0; nlp.m()];
    nlp.constraints(x, &mut g);
    // rows 3 + (k * n + i) * 3 + kind: kind 0 |T_m| / peak - 1, 1 the torque-speed line,
    // 2 |dq| / speed - 1
    let lim = &g[3..nlp.path_row0()];
    let (r, v) = (lim.iter().copied().enumerate())
        .filter(|(_, v)| *v > GRID_CONSTRAINT_TOLERANCE)
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let (i, kind) = ((r / 3) % n, r % 3);
    let l = nlp.limits[i];
    let joint = i + 1;
    Some(match kind {
        2 => PlanError::SpeedInfeasible {
            joint,
            needed: (1.0 + v) * l.speed,
            limit: l.speed,
        },
        _ => {
            let needed = (1.0 + lim[r - kind]) * l.peak;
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

/// The fixed end points against the path constraint (a violated end is infeasible
/// whatever the motion).
fn check_ends<M: PlanningModel>(p: &MovesProblem<M>, opt: &MovesOptions) -> Result<(), PlanError> {
    let Some(pc) = p.path else { return Ok(()) };
    for (u, seg, th) in [
        (0.0, Segment::Lift, &p.base.start),
        (1.0, Segment::Approach, &p.base.goal),
    ] {
        let g = pc.value(seg, th, None);
        if !(g <= opt.path_tolerance) {
            return Err(PlanError::PathInfeasible {
                time: u * p.base.duration,
                segment: seg,
                value: g,
                what: pc.describe(seg, th),
            });
        }
    }
    Ok(())
}

/// The cold start: zero corrections, the options' segment ends, the vertical laws
/// ending at 1.5 times their mean speed with zero acceleration and jerk; then `warm`
/// (the coefficients, optionally followed by s_l and s_a, or by all eight of
/// [`EXTRA`]).
fn start(np: usize, opt: &MovesOptions, warm: Option<&[f64]>) -> Vec<f64> {
    let mut x = vec![0.0; np + EXTRA];
    let (s_l, s_a) = opt.initial_segments;
    x[np..].copy_from_slice(&[s_l, s_a, 1.5 / s_l, 0.0, 0.0, 1.5 / (1.0 - s_a), 0.0, 0.0]);
    if let Some(w) = warm
        && [np, np + 2, np + EXTRA].contains(&w.len())
    {
        x[..w.len()].copy_from_slice(w);
        if w.len() == np + 2 {
            x[np + 2] = 1.5 / x[np];
            x[np + 5] = 1.5 / (1.0 - x[np + 1]);
        }
    }
    x
}

/// Plan a palletizing task (module doc of `moves`). `warm`: coefficients, optionally
/// followed by s_l and s_a, or by `[s_l, s_a, p_l, q_l, r_l, p_a, q_a, r_a]`
/// ([`MovesPlan::variables`]).
pub fn solve_moves<M: PlanningModel>(
    p: &MovesProblem<M>,
    opt: &MovesOptions,
    warm: Option<&[f64]>,
) -> Result<MovesPlan, PlanError> {
    check_moves(p, opt)?;
    check_ends(p, opt)?;
    let mut nlp = build(p, opt)?;
    let np = nlp.np();
    let mut x = start(np, opt, warm);
    if nlp.shape(&x).is_none() {
        return Err(PlanError::BadInput(
            "the start's vertical pieces leave the workspace or its segment ends are too close"
                .into(),
        ));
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
        let (runs, worst) = dense_path(&nlp, &x, opt);
        if runs.is_empty() {
            return plan(
                &mut nlp,
                p,
                opt,
                s,
                iterations,
                round + 1,
                worst.map(|w| w.g),
            );
        }
        if round == opt.max_rounds {
            let w = worst.expect("a violated sample");
            return Err(path_error(&nlp, &x, w));
        }
        for r in runs {
            nlp.add_check(&x, r.u);
        }
    }
    unreachable!("the last round returns")
}

/// The plan of a converged solve: sampled, with its checks.
fn plan<M: PlanningModel>(
    nlp: &mut MovesNlp<'_, M>,
    p: &MovesProblem<M>,
    opt: &MovesOptions,
    s: NlpSolution,
    iterations: usize,
    solves: usize,
    path_max: Option<f64>,
) -> Result<MovesPlan, PlanError> {
    let x = &s.x;
    let np = nlp.np();
    let model = p.base.model;
    let tt = p.base.duration;
    let (j, e) = nlp.energies(x);
    let grid_energy = (p.objective == MovesObjective::GridEnergy).then_some(e);
    let shape = nlp
        .shape(x)
        .ok_or_else(|| PlanError::BadInput("the optimum's pieces are not defined".into()))?;
    let traj = PiecewiseTrajectory {
        shape,
        tool: p.tool.boxed(),
    };
    let sampled = traj.sample("moves_optimal_direct", opt.direct.output_dt);
    let peaks = Some(p.limits.iter().map(|l| l.peak).collect());
    let (peak, met, violation) = limit_check(model, &sampled, &peaks);
    let (s_l, s_a) = (x[np], x[np + 1]);
    let (vertical_deviation, height_error) = vertical_checks(nlp, &traj, opt);
    let mut rates = [0.0; 6];
    rates.copy_from_slice(&x[np + 2..np + EXTRA]);
    Ok(MovesPlan {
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
        rates,
        j,
        grid_energy,
        vertical_deviation,
        height_error,
        path_max,
        violation: s.violation,
        evaluations: nlp.evaluations,
        solves,
        check_points: nlp.checks.len(),
    })
}

/// Largest horizontal deviation of the tool over the output samples within the lift and
/// the approach, and the height errors at s_l and s_a, m.
fn vertical_checks<M: PlanningModel>(
    nlp: &MovesNlp<'_, M>,
    traj: &PiecewiseTrajectory,
    opt: &MovesOptions,
) -> ([f64; 2], [f64; 2]) {
    let tt = nlp.frame.tt;
    let steps = output_steps(tt, opt.direct.output_dt);
    let ends = nlp.frame.points;
    let n = nlp.frame.n;
    let mut st = vec![[0.0; 4]; n];
    let theta = |t: f64, st: &mut Vec<[f64; 4]>| {
        traj.state(t, st);
        st.iter().map(|v| v[0]).collect::<Vec<f64>>()
    };
    let mut dev = [0.0f64; 2];
    for i in 0..=steps {
        let t = tt * i as f64 / steps as f64;
        let e = match traj.segment(t) {
            Segment::Lift => 0,
            Segment::Approach => 1,
            Segment::Transfer => continue,
        };
        let q = nlp.tool.tool_point(&theta(t, &mut st), None);
        let d = (q[0] - ends[e][0]).hypot(q[1] - ends[e][1]);
        dev[e] = dev[e].max(d);
    }
    let (t_l, t_a) = traj.segment_times();
    let mut height = [0.0; 2];
    for (e, t) in [(0, t_l), (1, t_a)] {
        let z = nlp.tool.tool_point(&theta(t, &mut st), None)[2];
        height[e] = (z - ends[e][2] - nlp.frame.heights[e]).abs();
    }
    (dev, height)
}

/// Largest violation of the boundary conditions (rad, rad/s, rad/s²): zero rates and
/// accelerations at both ends.
fn boundary_residual(traj: &PiecewiseTrajectory, start: &[f64], goal: &[f64]) -> f64 {
    let n = start.len();
    let mut st = vec![[0.0; 4]; n];
    let mut r: f64 = 0.0;
    let tt = traj.shape.frame.tt;
    for (t, target) in [(0.0, start), (tt, goal)] {
        traj.state(t, &mut st);
        for i in 0..n {
            r = r
                .max((st[i][0] - target[i]).abs())
                .max(st[i][1].abs())
                .max(st[i][2].abs());
        }
    }
    r
}
