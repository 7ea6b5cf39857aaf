#!/usr/bin/env bash
# epsil-compose, the process that hosts several services (services/compose/main.c): its refusals
# of bad arguments, a hosted service that fails at start-up stopping the process with its cause,
# and SIGTERM stopping every hosted service cleanly (each logs its stop and its last status).
#   test_compose.sh EPSIL-COMPOSE DOMAIN
set -u
exe=$1
domain=$2
dir=$(mktemp -d /tmp/epsil-it-compose-XXXXXX)
trap 'rm -rf "$dir"' EXIT
fail=0
check() { # check "what" condition...
  local what=$1; shift
  if "$@"; then echo "ok  : $what"; else echo "FAIL: $what"; fail=1; fi
}

"$exe" --profile net --domain "$domain" nosuch >"$dir/o1" 2>&1; rc=$?
check "an unknown service is refused (exit $rc)" test $rc -eq 2
check "  and named" grep -q "unknown service 'nosuch'" "$dir/o1"
"$exe" --profile net --domain "$domain" shaper shaper >"$dir/o2" 2>&1; rc=$?
check "a service given twice is refused (exit $rc)" test $rc -eq 2
check "  and named" grep -q "service 'shaper' given twice" "$dir/o2"
"$exe" --profile net --domain "$domain" >"$dir/o3" 2>&1; rc=$?
check "no service is refused (exit $rc)" test $rc -eq 2

# a hosted service that cannot start: its own error, then the process ends with failure
"$exe" --profile net --domain "$domain" --config "$dir/missing.ini" rack-fusion shaper >"$dir/o4" 2>&1; rc=$?
check "a service failing at start-up fails the process (exit $rc)" test $rc -eq 1
check "  with its cause (the missing config file)" grep -q "missing.ini" "$dir/o4"
check "  and the process says which service ended" grep -q "rack-fusion ended before it was ready" "$dir/o4"
check "  and starts no later service" bash -c "! grep -q 'shaper info: ready' '$dir/o4'"

# two services in one process, rig-sim given first, then SIGTERM: both stop, the process exits 0
"$exe" --profile net --domain "$domain" rig-sim shaper >"$dir/o5" 2>&1 &
pid=$!
for _ in $(seq 1 300); do
  grep -q "services ready in one process" "$dir/o5" && break
  kill -0 $pid 2>/dev/null || break
  sleep 0.1
done
check "two services ready in one process" grep -q "2 services ready in one process" "$dir/o5"
check "  each a service of its own (two ready lines)" test "$(grep -c ' info: ready (profile net' "$dir/o5")" -eq 2
first_ready=$(grep -m1 ' info: ready (profile net' "$dir/o5" | sed 's/^\[[^]]*\] //; s/ info:.*//')
check "  rig-sim, the clock master, started last (first ready: $first_ready)" test "$first_ready" = shaper
kill -TERM $pid
rc=124
for _ in $(seq 1 150); do
  if ! kill -0 $pid 2>/dev/null; then wait $pid; rc=$?; break; fi
  sleep 0.1
done
[ $rc -eq 124 ] && kill -KILL $pid 2>/dev/null
check "SIGTERM stops the process within 15 s, exit 0 (exit $rc)" test $rc -eq 0
check "  every hosted service saw the stop" test "$(grep -c 'stop from the hosting process' "$dir/o5")" -eq 2
check "  and published its last status" test "$(grep -c ' info: exit: cycles=' "$dir/o5")" -eq 2
[ $fail -eq 0 ] || { echo "--- log of the SIGTERM run:"; cat "$dir/o5"; }
exit $fail
