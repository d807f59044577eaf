#!/usr/bin/env bash
# Runs every test of Average Actions, setting up what they need first (idempotent):
#   1. the numpy core, report and CLI tests with numpy 2 and with numpy 1.26
#   2. the Blender tests with the PyPI bpy module at 4.2.0, 4.5.x and 5.0.1 (renders on 5.0.1)
#   3. the system tests on a real Blender binary (Debian's blender 4.3.2 in a chroot)
# Prints one summary line "tests: N passed, N failed, N skipped" and exits non-zero on failure.
# Usage: tools/run_tests.sh [pytest args...]     e.g. tools/run_tests.sh -x -k dtw
set -uo pipefail
cd "$(dirname "$0")/.."
REPO="$PWD"
CACHE="${AVERAGE_ACTIONS_CACHE:-$HOME/.cache/average-actions}"
OUT="$REPO/out/test-results"
rm -rf "$OUT"; mkdir -p "$OUT"
export AVERAGE_ACTIONS_CACHE="$CACHE" PYTHONDONTWRITEBYTECODE=1

tools/setup_env.sh || { echo "tests: 0 passed, 1 failed (environment setup)"; exit 1; }

status=0
run() {  # run NAME PYTHON PATHS...
  local name="$1" py="$2"; shift 2
  echo "=== $name ===" >&2
  "$py" -m pytest -p no:cacheprovider -q -rfEs --junitxml="$OUT/$name.xml" "$@" "${EXTRA[@]}"
  local rc=$?
  if [[ $rc -ne 0 ]]; then echo "!!! $name failed (exit $rc)" >&2; status=1; fi
}
EXTRA=("$@")

run core-numpy2 "$CACHE/venv-core/bin/python" tests/core tests/report tests/cli tests/outputs
run core-numpy126 "$CACHE/venv-core-np126/bin/python" tests/core tests/report tests/cli tests/outputs
for v in ${BPY_VERSIONS:-4.2.0 4.5.4 5.0.1}; do
  paths=(tests/blender)
  [[ "$v" == 5.* && -d tests/render ]] && paths+=(tests/render)
  AVERAGE_ACTIONS_REQUIRE_BPY=1 run "bpy-$v" "$CACHE/venv-bpy-$v/bin/python" "${paths[@]}"
done
[[ -d tests/system ]] && run real-blender "$CACHE/venv-core/bin/python" tests/system

"$CACHE/venv-core/bin/python" - "$OUT" <<'PY'
import sys, glob, xml.etree.ElementTree as ET
p = f = s = 0
for path in sorted(glob.glob(sys.argv[1] + "/*.xml")):
    root = ET.parse(path).getroot()
    for suite in ([root] if root.tag == "testsuite" else root.iter("testsuite")):
        t = int(suite.get("tests", 0)); fl = int(suite.get("failures", 0)) + int(suite.get("errors", 0))
        sk = int(suite.get("skipped", 0)); p += t - fl - sk; f += fl; s += sk
        print(f"  {path.rsplit('/', 1)[-1][:-4]:16s} {t - fl - sk:4d} passed {fl:3d} failed {sk:3d} skipped", file=sys.stderr)
print(f"tests: {p} passed, {f} failed, {s} skipped")
PY
exit $status
