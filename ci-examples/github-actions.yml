# GitHub Actions: gradbed's CI sweep as a gate, its verdicts shown as test results.
# Copy to .github/workflows/gradbed.yml in a repository that holds gradbed (or a crate
# that uses it through `cli::main_with`). The job fails when a threshold of
# stress/ci.toml is breached (exit 1); the JUnit file and the plots are kept either way.
name: gradbed gate
on: [push, pull_request]
jobs:
  sweep:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - uses: Swatinem/rust-cache@v2
      - name: Build
        run: cargo build --release --locked
      - name: Sweep (stress/ci.toml) as a gate
        run: |
          mkdir -p results
          ./target/release/gradbed stress stress/ci.toml --out results/ci.jsonl \
              --junit results/ci-junit.xml
      - name: Publish the verdicts
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: results/ci-junit.xml
      - name: Keep the results and plots
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: gradbed-ci-sweep
          path: results/
