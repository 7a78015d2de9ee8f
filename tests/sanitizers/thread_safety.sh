#!/usr/bin/env bash
# Clang's thread-safety analysis over the services: every ABSL_GUARDED_BY,
# ABSL_EXCLUSIVE_LOCKS_REQUIRED and ABSL_ACQUIRED_BEFORE in server/ and the
# model repository is checked, and any report is an error. GCC ignores the
# annotations, so without this pass they are comments.
#
#   bash tests/sanitizers/thread_safety.sh SOURCE_DIR BUILD_DIR
#
# BUILD_DIR is a configured build (its proto/gen holds the generated
# headers); the files are only parsed (-fsyntax-only), nothing is built.
set -euo pipefail
src=${1:?source dir}
build=${2:?build dir}
cxx=${CLANGXX:-clang++}
command -v "$cxx" >/dev/null || { echo "thread_safety: $cxx not found (deploy/install-deps.sh installs clang)"; exit 1; }

cd "$src"
files=(server/*/*.cc model/repository/*.cc)
flags=(-std=c++20 -fsyntax-only -I"$src" -I"$build/proto/gen" -isystem /usr/include/torch/csrc/api/include
       -Wthread-safety -Wthread-safety-beta -Werror=thread-safety -Wno-unknown-warning-option)
status=0
for f in "${files[@]}"; do
  "$cxx" "${flags[@]}" "$f" || { echo "thread_safety: $f"; status=1; }
done
((status == 0)) && echo "thread_safety: ${#files[@]} files, no report"
exit $status
