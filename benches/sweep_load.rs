//! Criterion benchmark of loading a sweep file whose list axis holds a million values
//! (the most runs a sweep may define): parsing, range checks and the duplicate check,
//! which must stay linear (or n log n) in the number of values. Issue 11, item 10:
//! the quadratic check it replaced took about 2 minutes for this file; the linear one
//! loads it in under a second (2026-12-15, this project's 2-core machine).

use std::fmt::Write;

use criterion::{criterion_group, criterion_main, Criterion};
use gradbed::stress::sweep::MAX_RUNS;
use gradbed::stress::Sweep;

fn load_million_value_axis(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let path = dir.path().join("million.toml");
    let mut text = String::from(
        "description = \"a list axis of a million values\"\n\
         seed = 1\n\
         samples = 1\n\
         failure_rms_error_kmh = 3.0\n\
         [axes]\n\
         scenario = [\"cruise-60s\"]\n\
         controller = [\"pid\"]\n\
         grade_amplitude_pct = [",
    );
    for k in 0..MAX_RUNS {
        let _ = write!(text, "{:.5}, ", k as f64 * 1e-5);
    }
    text.push_str("]\n");
    std::fs::write(&path, text).expect("write the sweep");
    let mut group = c.benchmark_group("sweep");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(12));
    group.bench_function("load_1e6_value_list_axis", |b| {
        b.iter(|| {
            let sweep = Sweep::load(&path, &["pid"]).expect("the sweep loads");
            assert_eq!(sweep.runs(), MAX_RUNS);
            sweep.runs()
        })
    });
    group.finish();
}

criterion_group!(benches, load_million_value_axis);
criterion_main!(benches);
