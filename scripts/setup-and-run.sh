#!/usr/bin/env bash
# Install what is missing, build, and run the main job: the bench as services over DDS.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
bash scripts/build.sh
mkdir -p runs
exec scripts/main-job.sh --json runs/up.json "$@"
