#!/usr/bin/env bash
# Set up (if needed), build, and run every test: the GoogleTest suite (ctest) and pytest.
# Long validation runs are not part of this: run them with `pytest -m slow`.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
echo "== ctest =="
ctest --test-dir build/release --output-on-failure -j2
echo "== pytest =="
"${PYTHON:-python3}" -m pytest -q -m "not slow" tests/python
