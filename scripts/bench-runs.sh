#!/usr/bin/env bash
# epsil bench runs: the main job (scripts/main-job.sh) N times in a row and its pass rate, with each
# run's verdict, worst input over the bare loop and settled eq. 19 sigma. Each run waits for the
# one before (one run per host: epsil up's lock). Exit 0 when at least --min runs passed.
# usage: scripts/bench-runs.sh [--count N] [--min M] [--out DIR] [-- EPSIL-UP-ARGS...]
set -uo pipefail
cd "$(dirname "$0")/.."
count=20 min= out=runs/bench-runs-$(date +%Y%m%d-%H%M%S)
while [ $# -gt 0 ]; do
    case $1 in
    --count) count=$2; shift 2 ;;
    --min) min=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --) shift; break ;;
    -h|--help) sed -n 2,5p "$0"; exit 0 ;;
    *) echo "bench-runs: unknown argument $1" >&2; exit 2 ;;
    esac
done
case $count in ''|*[!0-9]*|0) echo "bench-runs: --count $count: expected a count >= 1" >&2; exit 2 ;; esac
[ -n "$min" ] || min=$(( (count * 19 + 19) / 20 ))  # 19 of 20
mkdir -p "$out"
pass=0
declare -A seen
printf '%-4s %-20s %4s %10s %-40s %9s %9s\n' run verdict exit worst_x worst_input sigma_L sigma_R
for i in $(seq 1 "$count"); do
    j=$out/$(printf %02d "$i")
    scripts/main-job.sh --run-dir "$j" --json "$j.json" "$@" >"$j.log" 2>&1
    rc=$?
    line=$(python3 - "$j.json" "$rc" <<'PY'
import json, sys
try:
    a = json.load(open(sys.argv[1]))
except Exception:
    a = {}
b = a.get("bare_loop", {})
re = a.get("relative_error", {})
print("%s %s %.2f %s %.4f %.4f" % (a.get("verdict", "error"), sys.argv[2], b.get("worst_ratio", float("nan")),
      b.get("worst_input", "-") or "-", re.get("left", {}).get("sigma", float("nan")),
      re.get("right", {}).get("sigma", float("nan"))))
PY
)
    read -r v e w wi sl sr <<<"$line"
    printf '%-4s %-20s %4s %10s %-40s %9s %9s\n' "$i" "$v" "$e" "$w" "$wi" "$sl" "$sr"
    seen[$v]=$(( ${seen[$v]:-0} + 1 ))
    [ "$v" = pass ] && pass=$((pass + 1))
    [ "$rc" = 130 ] && break
done
summary=""
for k in "${!seen[@]}"; do summary="$summary $k ${seen[$k]}"; done
echo "bench runs: $pass of $count passed ($(( 100 * pass / count )) %), verdicts:$summary (logs and JSON in $out)"
[ "$pass" -ge "$min" ]
