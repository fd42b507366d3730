fn main() -> std::process::ExitCode {
    gradbed::cli::main_with(gradbed::control::ControllerRegistry::builtin())
}
