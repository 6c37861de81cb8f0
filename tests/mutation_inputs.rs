//! Seeded mutation suite, part 2 (issue 13): the structural URDF mutations and the input
//! files besides scenarios and drive files. Each mutant is loaded in process and must be
//! refused with an error naming its file, or load to finite values; never a panic.
//! - URDF structure (3000): a missing inertial, a negative mass, an inertia breaking the
//!   triangle inequality, a mimic of an unknown joint, a cycle, duplicate link and joint
//!   names, huge and NaN values, ... (`common::mutate::mutate_urdf_structure`). A URDF
//!   that loads gives a finite mass matrix and gravity at mid-range (or a typed error),
//!   and every fourth one is built into the virtual prototype.
//! - the loop-closure sidecar `palletizer.loops.toml` (500) and the allowed-collision
//!   matrix `palletizer.acm.toml` (1000);
//! - trajectory files (`profile = "file"`): CSV (1000) and JSON (500);
//! - measured files (`[measured]`, 1000).
//!
//! In all: 7000 cases (with tests/mutation.rs, 17,320).

mod common;
use common::mutate::{mutate_csv, mutate_json, mutate_toml, mutate_urdf_structure, names};
use common::repo;
use palletizer_energy::cell::acm::AllowedCollisions;
use palletizer_energy::description::{Description, LoopSidecar};
use palletizer_energy::drives::Drives;
use palletizer_energy::dynamics::rnea::Rdm;
use palletizer_energy::rng::SplitMix64;
use palletizer_energy::trajectory::Poly7;
use palletizer_energy::virtual_prototype::{VirtualPrototype, VpmSettings};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pe-mutin-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn shipped(p: &str) -> String {
    std::fs::read_to_string(repo(p)).unwrap()
}

/// A URDF mutant that loads: its RNEA (if it builds one) is finite at mid-range, and
/// (`build`) the prototype builds or refuses it with an error naming the file.
fn check_loaded(d: &Description, drives: &str, build: bool, what: &str) {
    use palletizer_energy::description::{MAX_LENGTH, MAX_MASS};
    for l in &d.links {
        if let Some(i) = &l.inertial {
            assert!(
                i.mass <= MAX_MASS && i.com.norm() <= MAX_LENGTH,
                "{what}: {i:?}"
            );
        }
    }
    for j in &d.joints {
        let x = j.origin.translation.vector;
        assert!(x.amax() <= MAX_LENGTH, "{what}: joint {} at {x:?}", j.name);
    }
    let Ok(rdm) = Rdm::new(d) else { return };
    if d.active.is_empty() {
        return;
    }
    let th = d.mid_range();
    let m = rdm.mass_matrix(&th);
    let g = rdm.gravity(&th);
    assert!(
        m.iter().chain(g.iter()).all(|x| x.is_finite()),
        "{what}: non-finite M or G at {th:?}: {m} {g}"
    );
    if build && let Ok(dr) = Drives::from_str(drives, "mutant.drives.toml", d) {
        if let Err(e) = VirtualPrototype::new(d, &dr, &VpmSettings::default()) {
            let msg = e.to_string();
            assert!(msg.contains("mutant.urdf"), "{what}: {msg}");
        }
    }
}

#[test]
fn structural_urdf_mutations_are_refused_or_load_to_finite_models() {
    let urdf = shipped("robots/palletizer.urdf");
    let drives = shipped("robots/palletizer.drives.toml");
    let mut rng = SplitMix64::new(13);
    let (mut refused, mut accepted) = (0, 0);
    for case in 0..3000 {
        let (mutant, what) = mutate_urdf_structure(&urdf, &mut rng);
        let what = format!("urdf case {case} ({what})");
        let res = catch_unwind(AssertUnwindSafe(|| {
            let d = Description::from_urdf_str(&mutant, "mutant.urdf")?;
            check_loaded(&d, &drives, case % 4 == 0, &what);
            Ok::<_, palletizer_energy::description::DescriptionError>(())
        }));
        match res {
            Err(_) => panic!("{what}: panic"),
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(msg.contains("mutant.urdf"), "{what}: {msg}");
                refused += 1;
            }
            Ok(Ok(())) => accepted += 1,
        }
    }
    println!("structural URDF mutants: {refused} refused, {accepted} loaded");
    assert!(
        refused > 1500 && accepted > 100,
        "{refused} refused, {accepted} accepted"
    );
}

#[test]
fn mutated_loop_sidecars_and_collision_matrices_are_refused_or_load() {
    let desc = Description::from_file(repo("robots/palletizer.urdf")).unwrap();
    let dir = temp_dir("side");
    let mut rng = SplitMix64::new(29);
    let loops = shipped("robots/palletizer.loops.toml");
    let acm = shipped("robots/palletizer.acm.toml");
    let links = names(&shipped("robots/palletizer.urdf"), "link");
    let (mut refused, mut accepted) = (0, 0);
    for case in 0..1500 {
        let is_loops = case < 500;
        let (mutant, what) = if !is_loops && case % 3 == 0 {
            // an allowed pair naming an unknown link, the same link twice, or one pair twice
            let l = &links[common::mutate::pick(&mut rng, links.len())];
            let extra = [
                "[[allowed]]\nlinks = [\"no_such_link\", \"base_link\"]\nreason = \"never\"\n"
                    .to_string(),
                format!("[[allowed]]\nlinks = [\"{l}\", \"{l}\"]\nreason = \"never\"\n"),
                "[[allowed]]\nlinks = [\"base_link\", \"big_arm\"]\nreason = \"never\"\n"
                    .to_string(),
                "[[allowed]]\nlinks = [\"base_link\", \"waist\"]\nreason = \"bogus\"\n".to_string(),
                "[[allowed]]\nlinks = [\"base_link\"]\nreason = \"never\"\n".to_string(),
            ];
            let k = common::mutate::pick(&mut rng, extra.len());
            (
                format!("{acm}\n{}", extra[k]),
                format!("pair appended: {}", extra[k]),
            )
        } else {
            mutate_toml(if is_loops { &loops } else { &acm }, &mut rng)
        };
        let name = if is_loops {
            "mutant.loops.toml"
        } else {
            "mutant.acm.toml"
        };
        let p = dir.join(name);
        std::fs::write(&p, &mutant).unwrap();
        let res = catch_unwind(AssertUnwindSafe(|| {
            if is_loops {
                LoopSidecar::from_file(&p, &desc)
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            } else {
                AllowedCollisions::from_toml_str(&mutant, &p.display().to_string(), &desc)
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }
        }));
        match res {
            Err(_) => panic!("case {case} ({name}: {what}): panic"),
            Ok(Err(msg)) => {
                assert!(msg.contains(name), "case {case} ({name}: {what}): {msg}");
                refused += 1;
            }
            Ok(Ok(())) => accepted += 1,
        }
    }
    println!("sidecar and matrix mutants: {refused} refused, {accepted} loaded");
    assert!(
        refused > 300 && accepted > 50,
        "{refused} refused, {accepted} accepted"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mutated_trajectory_and_measured_files_are_refused_or_load_finite() {
    use palletizer_energy::trajectory_file::{load, write};
    let desc = Description::from_file(repo("robots/palletizer.urdf")).unwrap();
    let active: Vec<String> = desc.active_names().iter().map(|s| s.to_string()).collect();
    let v_max: Vec<f64> = desc
        .active
        .iter()
        .map(|&a| desc.joints[a].velocity)
        .collect();
    let plan = Poly7::new(&[1.3734, 1.3044, 2.9946, 0.0], &[1.0, 1.1, 2.7, 0.3], 0.5).unwrap();
    let csv = write::csv(&plan, 0.01);
    let json = write::json(&plan, 0.01, &active);
    let measured: String = shipped("scenarios/data/door_velocity_measured_SYNTHETIC.csv")
        .lines()
        .take(60)
        .map(|l| format!("{l}\n"))
        .collect();
    let dir = temp_dir("files");
    let mut rng = SplitMix64::new(31);
    let (mut refused, mut accepted) = (0, 0);
    for case in 0..2500 {
        let (kind, name) = match case {
            0..1000 => ("trajectory", "mutant.csv"),
            1000..1500 => ("trajectory", "mutant.json"),
            _ => ("measured", "mutant_measured.csv"),
        };
        let (mutant, what) = match name {
            "mutant.json" => mutate_json(&json, &mut rng),
            "mutant.csv" => mutate_csv(&csv, &mut rng),
            _ => mutate_csv(&measured, &mut rng),
        };
        let p = dir.join(name);
        std::fs::write(&p, &mutant).unwrap();
        let res = catch_unwind(AssertUnwindSafe(|| {
            if kind == "trajectory" {
                load(&p, &active, &v_max).map(|s| {
                    let all = s.t.iter().chain(&s.q);
                    let rates = s.dq.iter().chain(&s.ddq).flatten();
                    all.chain(rates).all(|x| x.is_finite())
                })
            } else {
                palletizer_energy::measured::read(&p, active.len()).map(|m| {
                    let vals = m.channels.iter().flat_map(|c| &c.values);
                    m.t.iter().chain(vals).all(|x| x.is_finite())
                })
            }
        }));
        match res {
            Err(_) => panic!("case {case} ({name}: {what}): panic"),
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(msg.contains(name), "case {case} ({name}: {what}): {msg}");
                refused += 1;
            }
            Ok(Ok(finite)) => {
                assert!(
                    finite,
                    "case {case} ({name}: {what}): a non-finite value loaded"
                );
                accepted += 1;
            }
        }
    }
    println!("trajectory and measured file mutants: {refused} refused, {accepted} loaded");
    assert!(
        refused > 1000 && accepted > 100,
        "{refused} refused, {accepted} accepted"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
