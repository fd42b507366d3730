"""One build for the README's two commands: the test command compiles no registry crate
that the main command already compiled.

Reads cargo's output of `cargo run --release` and then of `cargo test --release` (its
`Compiling NAME vVERSION` lines; a crate of this repository carries its path and is not
a registry crate). A registry crate compiled by both was compiled twice, with two
feature sets (a dev-dependency turned on a feature of a crate the main build has):
fails naming each. The crates only the tests use are listed, compiled once as they
must be.

usage: python3 .ci/one_build.py RUN_OUTPUT TEST_OUTPUT
"""

import re
import sys

COMPILING = re.compile(r"^\s*Compiling (\S+) v(\S+)\s*$")


def registry_crates(path):
    """The registry crates (name, version) that cargo's output says it compiled."""
    crates = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            m = COMPILING.match(line)
            if m:
                crates.append((m.group(1), m.group(2)))
    return crates


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    run = registry_crates(sys.argv[1])
    test = registry_crates(sys.argv[2])
    if not run:
        sys.exit(f"{sys.argv[1]}: no `Compiling` line: the main command did not build (was the target dir warm?)")
    twice = sorted(set(run) & set(test))
    only_tests = sorted(set(test) - set(run))
    print(f"main command: {len(run)} registry crates compiled")
    print(f"test command: {len(test)} registry crates compiled, {len(only_tests)} of them only the tests use:")
    print("  " + ", ".join(f"{n} {v}" for n, v in only_tests))
    if twice:
        print(f"FAILED: the test command compiled again {len(twice)} registry crates the main command had built:")
        for n, v in twice:
            print(f"  {n} v{v}")
        print("a dev-dependency turns on another feature of each: see Cargo.toml's `shared-build` feature")
        sys.exit(1)
    print("one build: the test command compiled no registry crate a second time")


if __name__ == "__main__":
    main()
