//! Trial-steps per second of each backend and feedback model at 1, 64, 1 024
//! and 16 384 trials (`cargo bench`), through `Backend::run` as a sweep runs them: batches,
//! the trials' calibration runs and all. `cargo bench -- --test` (CI) runs
//! each once at small sizes, to show the benchmarks work; it measures nothing.
//! HFSWEEP_BENCH_STEPS sets the steps per trial (default 200).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use hfsweep::backend::cpu::Cpu;
use hfsweep::backend::cpu_ref::CpuRef;
use hfsweep::backend::gpu::Gpu;
use hfsweep::backend::lazy::DEFAULT_CUTOFF;
use hfsweep::backend::Backend;
use hfsweep::bench::{measure, sweep};
use hfsweep::model::rules::NAMES;
use std::time::Duration;

fn quick() -> bool {
    std::env::args().any(|a| a == "--test")
}

fn steps() -> u32 {
    if quick() {
        return 20;
    }
    std::env::var("HFSWEEP_BENCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200)
}

fn sizes(largest: usize) -> Vec<usize> {
    [1, 64, 1024, 16_384]
        .into_iter()
        .filter(|&n| n <= if quick() { 64 } else { largest })
        .collect()
}

fn throughput(c: &mut Criterion) {
    hfsweep::backend::gpu::quiet_loader();
    let steps = steps();
    let mut backends: Vec<(Box<dyn Backend>, usize)> = vec![
        (Box::new(CpuRef), 16_384),
        (
            Box::new(Cpu {
                cutoff: DEFAULT_CUTOFF,
            }),
            16_384,
        ),
    ];
    match Gpu::new(None, None) {
        // A software adapter is a correctness device: keep its runs short.
        Ok(g) => {
            let largest = if g.is_software() { 1024 } else { 16_384 };
            backends.push((Box::new(g), largest));
        }
        Err(e) => eprintln!("no GPU benchmark: {e:#}"),
    }
    for (backend, largest) in &backends {
        let mut group = c.benchmark_group(backend.name());
        group
            .sample_size(10)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(3));
        for trials in sizes(*largest) {
            for model in NAMES {
                let s = sweep(trials, steps, model);
                group.throughput(Throughput::Elements(trials as u64 * u64::from(steps)));
                group.bench_with_input(BenchmarkId::new(*model, trials), &s, |b, s| {
                    b.iter_custom(|iters| {
                        (0..iters)
                            .map(|_| {
                                let m = measure(backend.as_ref(), s).expect("the run succeeds");
                                Duration::from_secs_f64(m.seconds)
                            })
                            .sum()
                    })
                });
            }
        }
        group.finish();
    }
}

criterion_group!(benches, throughput);
criterion_main!(benches);
