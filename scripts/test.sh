#!/usr/bin/env bash
# Everything the tests need: packages, both builds (plain and ASan/UBSan), every suite.
# Ends with the runner's summary and one line "N passed, N failed".
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh || exit 1
bash scripts/build.sh --asan || exit 1
fail=0
echo "== meson test (unit, integration, replay; by hand: meson test -C build --suite faults-netem) =="
meson test -C build --print-errorlogs --num-processes 1 --suite unit --suite integration --suite replay || fail=1
echo "== meson test under ASan/UBSan (unit, replay) =="
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
  meson test -C build-asan --print-errorlogs --suite unit --suite replay --timeout-multiplier 4 \
  --num-processes 2 || fail=1
python3 - <<'PY' || true
import json, pathlib
tot = {"passed": 0, "failed": 0, "skipped": 0}
for d in ("build", "build-asan"):
    p = pathlib.Path(d) / "meson-logs" / "testlog.json"
    if not p.exists():
        continue
    for line in p.read_text().splitlines():
        r = json.loads(line)
        res = r.get("result")
        if res in ("OK", "EXPECTEDFAIL"):
            tot["passed"] += 1
        elif res == "SKIP":
            tot["skipped"] += 1
        else:
            tot["failed"] += 1
print(f"{tot['passed']} passed, {tot['failed']} failed, {tot['skipped']} skipped")
PY
exit $fail
