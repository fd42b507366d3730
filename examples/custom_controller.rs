//! A controller defined outside gradbed's own modules, run on the undulating road with
//! the set-point scenario through the experiment API, beside the built-in GA-SDC.
//!
//! ```sh
//! cargo run --release --example custom_controller
//! ```

#[path = "shared/proportional.rs"]
mod proportional;

use gradbed::control::ControllerRegistry;
use gradbed::experiment::Experiment;
use gradbed::record::Tee;
use gradbed::trace::CsvTrace;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let exp = Experiment::builder()
        .vehicle("e2o")
        .terrain("undulating")
        .scenario("set-point")
        .seed(0)
        .build()?;

    // The user's controller, with the experiment's (nominal) model of the car.
    let mut mine = proportional::ProportionalFf::new(exp.model(), 1.5);
    let csv_path = std::env::temp_dir().join("gradbed-custom-controller.csv");
    let mut sinks = Tee::new();
    sinks.push(CsvTrace::create(&csv_path)?);
    let outcome = exp.run_with(&mut mine, &mut sinks)?;

    // A built-in, from the registry, for comparison.
    let mut ga_sdc = exp.controller(&ControllerRegistry::builtin(), "ga-sdc")?;
    let baseline = exp.run(ga_sdc.as_mut())?;

    println!("e2o, undulating road, set-point scenario, seed 0");
    println!(
        "{:<10} {:>10} {:>12} {:>12}",
        "controller", "rise s", "RMS km/h", "steady km/h"
    );
    for s in [&outcome.summary, &baseline.summary] {
        let m = &s.metrics;
        let f = |v: Option<f64>| v.map_or("n/a".to_owned(), |x| format!("{x:.3}"));
        println!(
            "{:<10} {:>10} {:>12} {:>12}",
            s.controller,
            f(m.rise_time_s),
            f(m.rms_error_kmh),
            f(m.steady_state_error_kmh)
        );
    }
    println!(
        "trace of p-ff (with its ctrl_force_n, ctrl_error_mps columns): {}",
        csv_path.display()
    );
    if let Some(e) = outcome.summary.error {
        return Err(e.into());
    }
    Ok(())
}
