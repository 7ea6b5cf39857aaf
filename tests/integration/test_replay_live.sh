#!/usr/bin/env bash
# A live run replays bit for bit: `epsil up` (clock-paced, not --lockstep) for a few seconds,
# then `epsil replay RUN.h5 --service NAME` for every service, rig-sim included. Each step is fed
# the inputs its live step used (the outputs' record, epsil_rig.idl INPUTS_*), so every service
# must reproduce all of its recorded outputs (0 differing cycles), the held inputs and late
# companions of a loaded machine included; the recording starts at cycle 0 (rig-sim's cycle 0
# waits for the recorder, dds/service.h), and every output the replay compares was recorded.
#   test_replay_live.sh EPSIL PROFILE DOMAIN [--compose]
set -u
epsil=$1
profile=$2
domain=$3
shift 3
dir=$(mktemp -d /tmp/epsil-it-replay-XXXXXX)
trap 'rm -rf "$dir"' EXIT
fail=0
check() { # check "what" condition...
  local what=$1; shift
  if "$@"; then echo "ok  : $what"; else echo "FAIL: $what"; fail=1; fi
}

"$epsil" up --profile "$profile" --duration 4 --domain "$domain" --run-dir "$dir/run" "$@" >"$dir/up.out" 2>&1
rc=$?
check "epsil up --profile $profile $* ran (exit $rc)" test $rc -eq 0
if [ $rc -ne 0 ]; then
  tail -20 "$dir/up.out"
  exit 1
fi
rec="$dir/run/recording.h5"
for s in rig-sim rack-fusion vehicle-gateway shaper actuator-controller:left actuator-controller:right; do
  "$epsil" replay "$rec" --service "$s" --quiet >"$dir/replay.out" 2>&1
  rc=$?
  line=$(grep -E '^replay ' "$dir/replay.out")
  verdict=$(grep -E '^mismatching cycles|^nothing|^epsil replay:' "$dir/replay.out")
  echo "      $s: ${line#replay $s on $rec: }"
  echo "      $s: $verdict"
  check "$s replays identically (exit $rc)" test $rc -eq 0
  check "  every input the live steps used was recorded" grep -q ' 0 used live but not recorded' "$dir/replay.out"
  if [ $rc -ne 0 ]; then
    grep -E '^  ' "$dir/replay.out" | awk '$NF != "0"' | head -10
  fi
done
exit $fail
