//! The pruned grid stage (`[search] prune = true`, src/experiments/pick_point/prune.rs)
//! against the exhaustive one on the same grid: the same optimum, the same values for
//! every candidate evaluated to the end, a lower bound above the pruning bound for every
//! pruned one, and the same result for any thread count and any split into shards.

mod common;
use palletizer_energy::experiments::Silent;
use palletizer_energy::experiments::pick_point::{self, Candidate, Job, SearchOutcome};
use palletizer_energy::scenario::{ExperimentConfig, Scenario};

/// A 3 x 2 x 2 stack, a 16 x 16 grid (a coarse pass of 4 x 4), basis 6; `prune` as given.
fn scenario(name: &str, prune: bool) -> std::path::PathBuf {
    let sections = format!(
        r#"[stack]
box_size = [0.35, 0.35, 0.20]
counts = [3, 2, 2]
center = [1.5, 0.0, 0.6]
[search]
d_min = 1.0
elevations = 16
azimuths = 16
mean_speed = 1.5
refine = false
prune = {prune}
[planning]
boundary = "full"
jerk_penalty = 1e-2
basis = 6
[compare]
prototype = false
"#
    );
    common::search_scenario::search_scenario("prune", name, &sections)
}

fn run(p: &std::path::Path, shard: (usize, usize), threads: usize) -> SearchOutcome {
    run_merged(p, shard, threads, None)
}

fn run_merged(
    p: &std::path::Path,
    shard: (usize, usize),
    threads: usize,
    merged: Option<Vec<Candidate>>,
) -> SearchOutcome {
    let scn = Scenario::from_file(p).unwrap();
    let ExperimentConfig::PickPointSearch(config) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let robot = scn.load_robot().unwrap();
    let job = Job {
        config,
        shard,
        merged,
        clearance: pick_point::ClearanceMode::Lazy,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| pick_point::run(job, &robot, &Silent))
        .unwrap()
}

fn pruned(c: &Candidate) -> bool {
    c.reason.starts_with("pruned:")
}

/// Bit patterns of what a candidate carries into the files.
fn bits(c: &[Candidate]) -> Vec<(usize, usize, bool, String, [u64; 5])> {
    c.iter()
        .map(|x| {
            let v = [x.j_s, x.e_s, x.e_grid_s, x.score, x.worst_torque_ratio];
            (x.e, x.f, x.feasible, x.reason.clone(), v.map(f64::to_bits))
        })
        .collect()
}

#[test]
fn pruning_keeps_the_optimum_and_bounds_every_pruned_candidate() {
    let full = run(&scenario("full", false), (0, 1), 2);
    let cut = run(&scenario("cut", true), (0, 1), 2);
    let p = cut.prune.as_ref().expect("the J objective prunes");
    assert!(full.prune.is_none());
    let n_pruned = cut.candidates.iter().filter(|c| pruned(c)).count();
    // the test is only worth something if pruning happened
    assert!(n_pruned > 20, "{n_pruned} pruned");
    assert!(
        cut.solves < full.solves,
        "{} vs {}",
        cut.solves,
        full.solves
    );
    // the same optimum: the same grid point, and J_S to the solver's tolerance (LM stops
    // at a relative decrease of 1e-8, J to about 1e-7; warm starts differ)
    let (a, b) = (
        full.grid_best.as_ref().unwrap(),
        cut.grid_best.as_ref().unwrap(),
    );
    assert_eq!((a.e, a.f), (b.e, b.f));
    assert!(
        (a.j_s - b.j_s).abs() <= 1e-6 * a.j_s,
        "{} vs {}",
        a.j_s,
        b.j_s
    );
    // the bound is a feasible candidate's score, so the optimum is at or below it, up to
    // the spread of a candidate's J_S over warm starts (the pruning margin, 0.5 %;
    // measured here: the bound's candidate 0.17 % below its value in its row)
    let margin = pick_point::search::PRUNE_MARGIN;
    assert!(a.j_s <= p.bound * (1.0 + margin), "{} > {}", a.j_s, p.bound);
    assert_eq!(full.candidates.len(), cut.candidates.len());
    for (x, y) in full.candidates.iter().zip(&cut.candidates) {
        assert_eq!((x.e, x.f), (y.e, y.f));
        if pruned(y) {
            // a lower bound above the pruning bound, of a candidate that is not optimal
            assert!(y.score > p.bound * (1.0 + margin));
            assert!(y.j_s.is_nan() && !y.feasible);
            if x.feasible {
                assert!(
                    x.j_s >= y.score * (1.0 - 1e-6),
                    "({}, {}): J_S {} below its partial sum {}",
                    x.e,
                    x.f,
                    x.j_s,
                    y.score
                );
            }
        } else {
            // evaluated to the end: the same verdict and the same sums up to the
            // solver's tolerance (the warm starts of its pruned neighbours differ)
            assert_eq!(x.feasible, y.feasible, "({}, {}): {}", x.e, x.f, y.reason);
            if x.feasible {
                assert!((x.j_s - y.j_s).abs() <= 1e-6 * x.j_s, "({}, {})", x.e, x.f);
                assert!((x.e_s - y.e_s).abs() <= 1e-5 * x.e_s, "({}, {})", x.e, x.f);
            }
        }
    }
}

#[test]
fn pruned_search_is_identical_across_threads_and_shards() {
    let p = scenario("shards", true);
    let one = run(&p, (0, 1), 1).candidates;
    let two = run(&p, (0, 1), 2).candidates;
    assert_eq!(bits(&one), bits(&two));
    // shards each run the coarse pass and prune alike; merged through the CSV
    let mut shards: Vec<Candidate> = (0..2).flat_map(|k| run(&p, (k, 2), 2).candidates).collect();
    shards.sort_by_key(|c| (c.e, c.f));
    let back = pick_point::parse_candidates_csv(&pick_point::candidates_csv(&shards), "t").unwrap();
    let merged = run_merged(&p, (0, 1), 2, Some(back));
    // the certification's status is set on the merged (complete) run only
    let strip = |c: &[Candidate]| {
        let mut c = c.to_vec();
        c.iter_mut().for_each(|x| x.clearance.clear());
        bits(&c)
    };
    assert_eq!(strip(&merged.candidates), strip(&two));
    assert_eq!(merged.grid_best.map(|c| (c.e, c.f)), Some(one_best(&one)));
}

fn one_best(c: &[Candidate]) -> (usize, usize) {
    let b = pick_point::best(c).unwrap();
    (b.e, b.f)
}

/// A pruned candidate reached by the certification is evaluated in full, whether the
/// certification re-plans (with the link speed limits) or not (the grid stage's
/// context): it comes out feasible with values at or above its partial sum, or
/// infeasible with a task's reason, never still `pruned`.
#[test]
fn the_certification_evaluates_a_pruned_candidate_in_full() {
    use palletizer_energy::experiments::planning;
    let p = scenario("certify", true);
    let cut = run(&p, (0, 1), 2);
    let scn = Scenario::from_file(&p).unwrap();
    let ExperimentConfig::PickPointSearch(cfg) = &scn.experiment else {
        panic!("a pick-point search")
    };
    let robot = scn.load_robot().unwrap();
    common::search_context::with_grid_context(cfg, &robot, |grid| {
        let limited = pick_point::Context {
            speed_limits: Some(planning::speed_limits(&robot.desc, &robot.drives)),
            ..grid.clone()
        };
        // the three pruned candidates with the lowest partial sums
        let mut pruned: Vec<Candidate> = cut.candidates.into_iter().filter(pruned).collect();
        pruned.sort_by(|a, b| a.score.total_cmp(&b.score));
        assert!(pruned.len() >= 3);
        let contexts = [grid, &limited];
        for (i, mut c) in pruned.into_iter().take(3).enumerate() {
            let ctx = contexts[i % 2];
            let partial = c.score;
            pick_point::certify::apply(&ctx, None, &mut c);
            assert!(!c.reason.starts_with("pruned"), "{}", c.reason);
            assert_eq!(c.clearance, "checked");
            if c.feasible {
                // the speed rows can only raise J_S; the margin covers the warm starts
                let margin = pick_point::search::PRUNE_MARGIN;
                assert!(c.j_s >= partial * (1.0 - margin), "{} < {partial}", c.j_s);
                assert!(c.j_s.is_finite() && c.e_s.is_finite());
            } else {
                assert!(c.reason.starts_with("box"), "{}", c.reason);
            }
        }
    });
}
