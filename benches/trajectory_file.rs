//! Loading and resampling a 10-minute controller log at 1 kHz (600k samples, CSV), the
//! issue's target: at most 1 s and under 200 MB. Two files: positions only (the
//! not-a-knot spline) and positions, velocities and accelerations (quintic Hermite);
//! each is read, checked, interpolated and evaluated at every 1 ms output sample.
//! Memory: the samples are 600k x 4 x 8 bytes per quantity (19 MB; 77 MB with times,
//! rates and the knots' second derivatives) and the CSV is streamed line by line.

use criterion::{Criterion, criterion_group, criterion_main};
use palletizer_energy::trajectory::Trajectory;
use palletizer_energy::trajectory_file::{self, FileTrajectory};
use std::fmt::Write;
use std::hint::black_box;
use std::time::Duration;

const SAMPLES: usize = 600_000;

fn log(rates: bool) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("pe-bench-log-{rates}.csv"));
    let mut s = String::from("t,joint1,joint2,joint3,joint4");
    if rates {
        s.push_str(",djoint1,djoint2,djoint3,djoint4,ddjoint1,ddjoint2,ddjoint3,ddjoint4");
    }
    s.push('\n');
    for i in 0..SAMPLES {
        let t = i as f64 * 1e-3;
        let w = 0.5;
        let q = [
            0.3 * (w * t).sin(),
            1.1 + 0.1 * (w * t).cos(),
            2.9,
            0.2 * (w * t).sin(),
        ];
        let _ = write!(s, "{t}");
        for x in q {
            let _ = write!(s, ",{x}");
        }
        if rates {
            for _ in 0..8 {
                let _ = write!(s, ",{}", 0.01 * (w * t).cos());
            }
        }
        s.push('\n');
    }
    std::fs::write(&p, s).unwrap();
    p
}

fn bench(c: &mut Criterion) {
    let names: Vec<String> = (1..=4).map(|k| format!("joint{k}")).collect();
    let v_max = [2.0; 4];
    let mut g = c.benchmark_group("trajectory_file");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for rates in [false, true] {
        let path = log(rates);
        let label = if rates {
            "load_resample_600k_csv_hermite"
        } else {
            "load_resample_600k_csv_spline"
        };
        g.bench_function(label, |b| {
            b.iter(|| {
                let s = trajectory_file::load(&path, &names, &v_max).unwrap();
                let tr = FileTrajectory::new("log", s);
                let (mut q, mut dq, mut ddq) = ([0.0; 4], [0.0; 4], [0.0; 4]);
                let mut acc = 0.0;
                for k in 0..SAMPLES {
                    tr.eval(k as f64 * 1e-3, &mut q, &mut dq, &mut ddq);
                    acc += ddq[0];
                }
                black_box(acc)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
