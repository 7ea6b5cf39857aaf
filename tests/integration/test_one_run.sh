#!/usr/bin/env bash
# One run per host and domain: a first `epsil up --profile P --duration 8`, then 2 s later a second
# on the same domain. The second must be refused (exit 6, verdict refused) naming the first's pid,
# without starting anything; the first must run undisturbed: not refused, its services' cycles
# and its recording complete (no sample lost by seq). A RouDi no epsil up started (shm): refused too.
# usage: test_one_run.sh EPSIL PROFILE DOMAIN
set -u
epsil=$1 profile=$2 domain=$3
tmp=$(mktemp -d /tmp/epsil-it-onerun-XXXXXX)
export EPSIL_LOCK_DIR=$tmp
fail=0
rt=()  # as stack_test: the services SCHED_FIFO when this process may (EPSIL_IT_NO_RT=1: not)
if [ "${EPSIL_IT_NO_RT:-0}" = 0 ] && chrt -f 1 true 2>/dev/null; then rt=(--rt-priority 10); fi
say() { echo "$1: $2"; [ "$1" = ok ] || fail=1; }
"$epsil" up --profile "$profile" --domain "$domain" --duration 8 --allow-trip "${rt[@]}" --run-dir "$tmp/a" \
    --json "$tmp/a.json" >"$tmp/a.out" 2>&1 &
first=$!
sleep 2
"$epsil" up --profile "$profile" --domain "$domain" --duration 8 --run-dir "$tmp/b" --json "$tmp/b.json" \
    >"$tmp/b.out" 2>&1
rc_b=$?
wait "$first"
rc_a=$?
echo "--- second run (rc $rc_b)"; cat "$tmp/b.out"
echo "--- first run (rc $rc_a)"; tail -n 30 "$tmp/a.out"
[ "$rc_b" = 6 ] && say ok "the second run exited 6 (refused)" || say FAIL "the second run exited $rc_b, not 6"
grep -q "pid $first," "$tmp/b.out" && say ok "the refusal names the first run's pid $first" ||
    say FAIL "the refusal does not name pid $first"
grep -q "domain $domain" "$tmp/b.out" && say ok "the refusal names the domain" || say FAIL "no domain in the refusal"
[ ! -e "$tmp/b/recording.h5" ] && say ok "the second run started nothing" || say FAIL "the second run recorded"
python3 - "$tmp/a.json" "$tmp/b.json" <<'PY' || fail=1
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
ok = True
def say(c, m):
    global ok
    print(("ok: " if c else "FAIL: ") + m)
    ok &= c
say(b.get("verdict") == "refused" and b.get("exit_status") == 6, "second JSON: verdict %s" % b.get("verdict"))
say(a.get("verdict") == "pass", "first run: verdict %s %s" % (a.get("verdict"), a.get("reasons")))
svc = a.get("services", {})
for n in ["rig-sim", "rack-fusion", "vehicle-gateway", "shaper", "actuator-controller/L", "actuator-controller/R"]:
    c = svc.get(n, {}).get("cycles", 0)
    say(c > 0.7 * 8000, "first run: %s ran %d cycles (~8000)" % (n, c))
# complete as stack_test counts it: at most a ring overflow after a stall, 1 in 10^4 samples
rec = a.get("recorder", {})
rs, rg = rec.get("samples", 0), rec.get("gaps", -1)
say(rs > 8 * 0.7 * 8000 and 0 <= rg <= 1e-4 * rs, "first run: recording complete (%d samples, %d lost by seq)" % (rs, rg))
sys.exit(0 if ok else 1)
PY
# shm: a RouDi that no epsil up started (none holds the lock) is not shared either
if [ "$profile" = shm ] && ! pgrep -x iox-roudi >/dev/null && [ -x /usr/bin/iox-roudi ]; then
    /usr/bin/iox-roudi -c "$(dirname "$0")/../../deploy/roudi.toml" >"$tmp/roudi.log" 2>&1 &
    roudi=$!
    # up once its management segment is there (what epsil up looks for, with its socket)
    for _ in $(seq 100); do [ -e /dev/shm/iceoryx_mgmt ] && break; sleep 0.1; done
    sleep 1
    "$epsil" up --profile shm --domain "$domain" --duration 2 --run-dir "$tmp/c" >"$tmp/c.out" 2>&1
    rc_c=$?
    kill -TERM "$roudi"; wait "$roudi" 2>/dev/null
    cat "$tmp/c.out"
    [ "$rc_c" = 6 ] && grep -q "iox-roudi runs that no epsil up started" "$tmp/c.out" &&
        say ok "a shm run beside a RouDi it did not start is refused (exit 6) with the reason" ||
        say FAIL "a shm run beside a stray RouDi exited $rc_c"
fi
rm -rf "$tmp"
exit $fail
