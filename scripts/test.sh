#!/usr/bin/env bash
# Set up (if needed), build, and run every test: the GoogleTest suite (ctest) and pytest.
# Long validation runs are not part of this: run them with `pytest -m slow`.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
# The build without the AVX-512 copies (cmake -DSAWFLOW_SIMD_DISPATCH=OFF, or a compiler other
# than GCC on x86-64) must compile too: the soft engine's sources checked that way (seconds).
echo "== soft/ without SIMD dispatch (syntax) =="
for source in soft/*.cpp; do
    "${CXX:-c++}" -std=c++17 -fsyntax-only -DSAWFLOW_NO_SIMD_DISPATCH -I. "$source"
done
echo "== ctest =="
ctest --test-dir build/release --output-on-failure -j2
echo "== pytest =="
"${PYTHON:-python3}" -m pytest -q -m "not slow" tests/python
