#!/usr/bin/env bash
# Builds the test PI controller as co-simulation FMUs: OUT_DIR/pi2.fmu (FMI 2.0) and
# OUT_DIR/pi3.fmu (FMI 3.0), for this machine (x86_64 Linux), from pi_controller.c and
# the model descriptions beside it (the same FMUs tests/fmu.rs builds). Needs gcc and
# python3 (its zipfile packs the archive).
#   tests/fmu-src/build.sh OUT_DIR
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:?usage: build.sh OUT_DIR}"
mkdir -p "$out"
interface='<CoSimulation modelIdentifier="pi" canHandleVariableCommunicationStepSize="true" canBeInstantiatedOnlyOncePerProcess="false"/>'
for v in 2 3; do
    stage="$(mktemp -d)"
    if [ "$v" = 2 ]; then platform=linux64; else platform=x86_64-linux; fi
    mkdir -p "$stage/binaries/$platform"
    gcc -shared -fPIC -O2 -ffp-contract=off -Wall -Werror -DFMI_MAJOR="$v" \
        -o "$stage/binaries/$platform/pi.so" "$here/pi_controller.c"
    sed "s|@INTERFACE@|$interface|" "$here/pi-fmi$v.xml" > "$stage/modelDescription.xml"
    python3 - "$stage" "$out/pi$v.fmu" <<'PY'
import os, sys, zipfile
stage, fmu = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
    for folder, _, files in os.walk(stage):
        for f in sorted(files):
            path = os.path.join(folder, f)
            z.write(path, os.path.relpath(path, stage))
PY
    rm -rf "$stage"
    echo "built $out/pi$v.fmu"
done
