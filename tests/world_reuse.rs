//! World reuse across runs: a worker's `WorldCache` hands a run the first
//! terrain tile an earlier run on the same road built. A run on a reused world is the
//! run on a fresh one, bit for bit, whatever ran on the cache before it: case A, then B
//! (another road), then A again on one cache give A's fresh result exactly.

use crate::common;

use gradbed::control::ControllerRegistry;
use gradbed::experiment::{Experiment, Outcome};
use gradbed::sim::WorldCache;

fn experiment(terrain: &str, seed: u64) -> Experiment {
    Experiment::builder()
        .data_dir(common::root())
        .terrain(terrain)
        .scenario("cruise-60s")
        .duration_s(8.0)
        .seed(seed)
        .build()
        .unwrap()
}

/// Everything a run reports that physics decides, as text (`{:?}` prints every f64
/// exactly, so equal text is equal bits).
fn fingerprint(o: &Outcome) -> String {
    let s = &o.summary;
    // The controller's compute times are the wall clock's, not the physics'.
    let mut metrics = s.metrics.clone();
    metrics.control_step_ns_median = None;
    metrics.control_step_ns_p99 = None;
    format!(
        "{:?} {:?} {:?} {:?} {} {:?} {:?}",
        metrics, s.energy, s.peak_accel_mps2, s.drive_quality, s.impacts, o.failure, o.samples
    )
}

fn run(exp: &Experiment, controller: &str, cache: Option<(&str, &mut WorldCache)>) -> String {
    let mut c = exp.controller(&ControllerRegistry::builtin(), controller).unwrap();
    let outcome = match cache {
        Some((key, cache)) => exp.run_reusing(&mut *c, key, cache).unwrap(),
        None => exp.run(&mut *c).unwrap(),
    };
    assert!(outcome.failure.is_none(), "{:?}", outcome.failure);
    fingerprint(&outcome)
}

#[test]
fn a_reused_world_gives_the_fresh_worlds_run_bit_for_bit() {
    let a = experiment("undulating", 7);
    let b = experiment("crossfall-5pct", 8);
    let fresh_a = run(&a, "pid", None);
    let fresh_b = run(&b, "ga-sdc", None);
    let mut cache = WorldCache::new();
    let first_a = run(&a, "pid", Some(("undulating", &mut cache)));
    let then_b = run(&b, "ga-sdc", Some(("crossfall", &mut cache)));
    let again_a = run(&a, "pid", Some(("undulating", &mut cache)));
    assert_eq!(first_a, fresh_a, "A built into the cache");
    assert_eq!(then_b, fresh_b, "B after A");
    assert_eq!(again_a, fresh_a, "A again, on the reused tile, after B");
    let stats = cache.stats();
    assert_eq!((stats.built, stats.reused), (2, 1), "{stats:?}");
    // Another seed on the same road (a sweep's other draw) reuses it too.
    let a2 = experiment("undulating", 9);
    assert_eq!(run(&a2, "pid", Some(("undulating", &mut cache))), run(&a2, "pid", None));
    assert_eq!(cache.stats().reused, 2);
}

/// A key that names two different roads cannot hand one the other's tile: the
/// heights at three stations are checked on every hit, and a mismatch rebuilds.
#[test]
fn a_key_naming_two_roads_rebuilds() {
    let a = experiment("undulating", 1);
    let b = experiment("flat", 1);
    let mut cache = WorldCache::new();
    run(&a, "pid", Some(("same key", &mut cache)));
    let on_b = run(&b, "pid", Some(("same key", &mut cache)));
    assert_eq!(on_b, run(&b, "pid", None));
    assert_eq!(cache.stats().built, 2);
}
