//! Speed of one RDM inverse-dynamics evaluation of the full palletizer (11 bodies after
//! merging fixed links, 7 mimic couplings), f64 and with 12-direction dual numbers.
//! Target (issue 2): at most 1 us per f64 call on this machine.

use criterion::{Criterion, criterion_group, criterion_main};
use num_dual::DualSVec64;
use palletizer_energy::description::Description;
use palletizer_energy::dynamics::rnea::{Rdm, RneaWorkspace};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let d = Description::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/robots/palletizer.urdf"
    ))
    .unwrap();
    let rdm = Rdm::new(&d).unwrap();
    let th = [0.3, 1.1, 2.9, 0.2];
    let dth = [0.5, -0.8, 1.2, 0.4];
    let ddth = [1.0, 2.0, -1.5, 0.3];
    let mut ws = RneaWorkspace::<f64>::new(&rdm);
    let mut tau = [0.0; 4];
    c.bench_function("rdm_inverse_dynamics_f64", |b| {
        b.iter(|| {
            rdm.inverse_dynamics_into(
                &mut ws,
                black_box(&th),
                black_box(&dth),
                black_box(&ddth),
                1.0,
                &mut tau,
            );
            black_box(tau[1])
        })
    });
    type D = DualSVec64<12>;
    let mk = |x: &[f64; 4], off: usize| -> Vec<D> {
        (0..4)
            .map(|k| D::from_re(x[k]).derivative(off + k))
            .collect()
    };
    let (a, b_, cc) = (mk(&th, 0), mk(&dth, 4), mk(&ddth, 8));
    let mut wsd = RneaWorkspace::<D>::new(&rdm);
    let mut taud = vec![D::from_re(0.0); 4];
    c.bench_function("rdm_inverse_dynamics_dual12", |b| {
        b.iter(|| {
            rdm.inverse_dynamics_into(
                &mut wsd,
                black_box(&a),
                black_box(&b_),
                black_box(&cc),
                1.0,
                &mut taud,
            );
            black_box(taud[1].re)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
