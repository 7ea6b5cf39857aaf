#!/usr/bin/env bash
# Outside DDS clients join an already running bench (docs/interop.md):
#   test_fastdds.sh EPSIL FASTDDS_SUB FASTDDS_XML CYCLONE_SUB CYCLONE_XML INTEROP_CHECK DOMAIN [--ros2]
# starts `epsil up --profile net` (with --ros2 under the ROS 2 names, $EPSIL_DDS_ROS2_NAMES=1),
# waits until it runs armed, then starts two clients side by side: the Fast DDS subscriber
# (epsil-fastdds-sub, the discovery of FASTDDS_XML) and a Cyclone C one (epsil-cyclone-sub,
# CYCLONEDDS_URI=CYCLONE_XML, the net profile's file). After the run it compares what each
# received with the recording (interop_check). Exit 0 pass, 1 fail, 77 skip (fastddsgen not
# installed).
set -u
epsil=$1 sub=$2 xml=$3 cyc=$4 cyc_xml=$5 check=$6 domain=$7 mode=${8:-}
if ! command -v fastddsgen >/dev/null 2>&1; then
    echo "skip: fastddsgen is not installed (scripts/deps.sh installs it with libfastrtps-dev)"
    exit 77
fi
if [ ! -x "$sub" ]; then
    echo "FAIL: the Fast DDS subscriber was not built (fastddsgen, libfastrtps-dev or a C++ compiler was missing"
    echo "      when the build was configured): run scripts/deps.sh, then meson setup --reconfigure"
    exit 1
fi
tmp=$(mktemp -d)
up_pid=
cleanup() {
    [ -n "$up_pid" ] && kill "$up_pid" 2>/dev/null && wait "$up_pid" 2>/dev/null
    rm -rf "$tmp"
}
trap cleanup EXIT
fail() {
    echo "FAIL: $*"
    echo "--- epsil up:"; tail -25 "$tmp/up.out"
    exit 1
}

stack_env=()
sub_args=()
if [ "$mode" = "--ros2" ]; then
    stack_env=(EPSIL_DDS_ROS2_NAMES=1)
    sub_args=(--ros2)
fi
# the stack first: 10 s armed, the client joins it about 1 s in and reads 5 s
env "${stack_env[@]}" "$epsil" up --profile net --domain "$domain" --duration 10 --run-dir "$tmp/run" \
    > "$tmp/up.out" 2>&1 &
up_pid=$!
for _ in $(seq 150); do
    grep -q '^up ' "$tmp/up.out" && break
    kill -0 "$up_pid" 2>/dev/null || fail "epsil up ended before its run"
    sleep 0.2
done
grep -q '^up ' "$tmp/up.out" || fail "the stack is not running armed after 30 s"
echo "stack running (domain $domain${mode:+, ROS 2 names}); the Fast DDS and Cyclone subscribers join it"
CYCLONEDDS_URI="file://$cyc_xml" "$cyc" --domain "$domain" --seconds 5 --out "$tmp/cyclone.txt" "${sub_args[@]}" \
    > "$tmp/cyclone.out" 2>&1 &
cyc_pid=$!
"$sub" --xml "$xml" --domain "$domain" --seconds 5 --out "$tmp/fastdds.txt" "${sub_args[@]}" \
    || fail "epsil-fastdds-sub failed"
wait "$cyc_pid" || { cat "$tmp/cyclone.out"; fail "epsil-cyclone-sub failed"; }
cat "$tmp/cyclone.out"
wait "$up_pid"
rc=$?
up_pid=
[ "$rc" -eq 0 ] || fail "epsil up exited $rc"
[ -f "$tmp/run/recording.h5" ] || fail "no recording in $tmp/run"
status=0
for c in fastdds cyclone; do
    echo "-- $c subscriber against the recording"
    "$check" --recording "$tmp/run/recording.h5" --samples "$tmp/$c.txt" --min 100 "${sub_args[@]}" || status=1
done
exit $status
