//! The whole gradbed command line with one more controller: `p-ff` (examples/shared/
//! proportional.rs) is registered beside the built-ins and can be used in `run`,
//! `compare` and as a value of a sweep's `controller` axis.
//!
//! ```sh
//! cargo run --release --example custom_cli -- run --controller p-ff --no-record
//! cargo run --release --example custom_cli -- compare
//! cargo run --release --example custom_cli -- stress stress/examples/custom-controller.toml --out /tmp/p-ff.jsonl
//! ```

#[path = "shared/proportional.rs"]
mod proportional;

use gradbed::control::ControllerRegistry;

fn main() -> std::process::ExitCode {
    let mut registry = ControllerRegistry::builtin();
    registry.register_fn(
        "p-ff",
        "proportional feedback with grade feedforward (examples/shared/proportional.rs)",
        |model| Box::new(proportional::ProportionalFf::new(model, 1.5)),
    );
    gradbed::cli::main_with(registry)
}
