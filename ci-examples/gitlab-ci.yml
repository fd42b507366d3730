# GitLab CI: gradbed's CI sweep as a gate; GitLab shows the JUnit file in the merge
# request's test report and keeps the plots as artifacts. Copy into .gitlab-ci.yml.
gradbed-sweep:
  image: rust:latest
  stage: test
  timeout: 1h
  script:
    - cargo build --release --locked
    - mkdir -p results
    - ./target/release/gradbed stress stress/ci.toml --out results/ci.jsonl --junit results/ci-junit.xml
  artifacts:
    when: always
    paths:
      - results/
    reports:
      junit: results/ci-junit.xml
