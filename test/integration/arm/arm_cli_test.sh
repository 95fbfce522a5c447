#!/bin/sh
# coharvest_arm's command line: --help, and refusals of bad configs with exit code 2 and a
# message that names the file and the field (run inside run_isolated.sh: nothing may leak
# onto a network even if a refusal came too late).
# Usage: arm_cli_test.sh COHARVEST_ARM SOURCE_DIR
set -u
arm="$1"
src="$2"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0

fail() {
  echo "FAIL: $*"
  failures=$((failures + 1))
}

# expect CODE PATTERN ARGS...: exit code CODE and PATTERN (grep -F) in stdout+stderr.
expect() {
  code="$1"
  pattern="$2"
  shift 2
  out=$("$arm" "$@" 2>&1)
  rc=$?
  [ "$rc" -eq "$code" ] || fail "coharvest_arm $* exited $rc, expected $code; output: $out"
  printf '%s' "$out" | grep -qF -- "$pattern" || fail "coharvest_arm $* did not print '$pattern'; output: $out"
}

expect 0 "--role" --help
expect 2 "--config is required" --role grasp
expect 2 "--role" --role picker --config "$src/deploy/config/grasp_arm.yaml"
expect 2 "$tmp/missing.yaml" --role grasp --config "$tmp/missing.yaml"
expect 2 "field 'role'" --role search --config "$src/deploy/config/grasp_arm.yaml"

sed 's/^base_xyz:.*$//' "$src/deploy/config/grasp_arm.yaml" > "$tmp/no_base.yaml"
expect 2 "field 'base_xyz'" --role grasp --config "$tmp/no_base.yaml"

sed 's/^  confidence: 0.25/  confidence: 7/' "$src/deploy/config/grasp_arm.yaml" > "$tmp/bad_conf.yaml"
expect 2 "field 'detector.confidence'" --role grasp --config "$tmp/bad_conf.yaml"

sed 's#^  model: models/yolo/apple.cfg.*$#  model: models/yolo/no_such_model.cfg#' "$src/deploy/config/grasp_arm.yaml" > "$tmp/no_model.yaml"
expect 2 "field 'detector.model'" --role grasp --config "$tmp/no_model.yaml"

printf 'role: grasp\nbase_xyz: [0, 0, 1]\nscan_viewpoints_deg: [[0, -90, 90]]\nbin_q_deg: [0, -90, 90, -90, -90, 0]\n' > "$tmp/short_view.yaml"
expect 2 "field 'scan_viewpoints_deg[0]'" --role grasp --config "$tmp/short_view.yaml"

expect 2 "arms.grasp" --role grasp --config "$src/deploy/config/grasp_arm.yaml" --scene "$src/deploy/config/search_arm.yaml"

if [ "$failures" -ne 0 ]; then
  echo "$failures check(s) failed"
  exit 1
fi
echo "all coharvest_arm CLI checks passed"
