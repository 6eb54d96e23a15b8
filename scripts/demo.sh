#!/usr/bin/env bash
# Set up (if needed) and run the demo: h = 8, s = 20, f = 0.5 for 200 cycles; writes the run
# file and the profile and snapshot pictures into ./sawflow-demo and prints the profile.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
exec "${PYTHON:-python3}" -m sawflow demo -o sawflow-demo "$@"
