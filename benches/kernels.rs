//! Per-function benchmarks (the evaluators' throughput is `quadtune-gpu bench`): the f32
//! special functions, polynomial (src/num/special.rs) against the standard library, and one
//! controller sample of the cascade in f64, f32 and 8 f32 lanes. Not a timed test:
//!
//!     cargo bench --bench kernels
//!
//! Compiled for the build's target features (the baseline unless RUSTFLAGS says otherwise),
//! so the lane figures here are the portable copy's, not the run-time-dispatched AVX ones.

use quadtune::model::scenario::Scenario;
use quadtune::model::Kinematics;
use quadtune::num::{special, Lanes, Real};
use quadtune::sim::physics::Physics;
use quadtune::sim::{control_with, RunSetup};
use std::hint::black_box;
use std::time::Instant;

fn time(label: &str, per: &str, n: u64, f: impl Fn() -> f32) {
    let t0 = Instant::now();
    let mut acc = 0.0;
    for _ in 0..n {
        acc += f();
    }
    let dt = t0.elapsed().as_secs_f64();
    black_box(acc);
    println!("{label:<40} {:>8.2} ns/{per}", dt * 1e9 / n as f64);
}

fn sample<T: Real>(physics: &Physics, genome: &[f64; 72]) -> impl Fn() -> f32 {
    let su = RunSetup::<T>::new(physics, genome, Scenario::Step);
    let mut x = [T::zero(); 12];
    x[3] = T::c(0.1);
    x[4] = T::c(-0.05);
    x[5] = T::c(0.3);
    x[6] = T::c(0.2);
    move || {
        let xs = black_box(x);
        let kin = Kinematics::of(&xs);
        let ints = [T::c(0.1); 6];
        let mut inputs = |l: usize, _: T, r: T| (r, ints[l]);
        let cs = control_with(&su, T::c(1.0), &xs, &kin, &[T::zero(); 12], &mut inputs);
        cs.control[5].lane(0) as f32
    }
}

fn main() {
    let xs: Vec<f32> = (0..1024).map(|i| -3.0 + 6.0 * i as f32 / 1024.0).collect();
    let values = |f: &dyn Fn(f32) -> f32| -> f32 { xs.iter().map(|&x| f(x)).sum::<f32>() / 1024.0 };
    let reps = 20_000;
    let per = |label: &str, f: &dyn Fn(f32) -> f32| {
        let t0 = Instant::now();
        let mut acc = 0.0;
        for _ in 0..reps {
            acc += values(&|x| f(black_box(x)));
        }
        black_box(acc);
        let ns = t0.elapsed().as_secs_f64() * 1e9 / (reps as f64 * 1024.0);
        println!("{label:<40} {ns:>8.2} ns/value");
    };
    per("exp (polynomial)", &special::exp::<f32>);
    per("exp (std f32)", &f32::exp);
    per("ln (polynomial)", &|x| special::ln::<f32>(x.abs() + 1e-3));
    per("ln (std f32)", &|x| (x.abs() + 1e-3).ln());
    per("sin_cos (polynomial)", &|x| special::sin_cos::<f32>(x).0);
    per("sin_cos (std f32)", &|x| x.sin_cos().0);

    let physics = Physics::default();
    let genome = quadtune::model::paper::nlpid_gains().genome();
    let m = 2_000_000;
    time(
        "controller sample, f64",
        "sample",
        m,
        sample::<f64>(&physics, &genome),
    );
    time(
        "controller sample, f32",
        "sample",
        m,
        sample::<f32>(&physics, &genome),
    );
    time(
        "controller sample, 8 lanes",
        "8 samples",
        m,
        sample::<Lanes<8>>(&physics, &genome),
    );
}
