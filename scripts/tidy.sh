#!/usr/bin/env bash
# clang-tidy (.clang-tidy at the root) on the product code: kin, rt (with rt/core), hal,
# comms and firmware (the programs and firmware/app). Tests stay out: they use gtest macros
# and fixtures the naming and size rules are not written for.
#
#   scripts/tidy.sh [BUILD_DIR]      default build/dev; needs BUILD_DIR/compile_commands.json,
#                                    which configuring any preset writes (no build needed)
#   C3_TIDY_JOBS=N                   parallel clang-tidy processes (default: nproc)
#
# Exits non-zero on any warning: .clang-tidy sets WarningsAsErrors '*'. CI runs it (.ci/run).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-${root}/build/dev}" && pwd)"
jobs="${C3_TIDY_JOBS:-$(nproc)}"
tidy="$(command -v clang-tidy-14 || command -v clang-tidy)"
runner="$(command -v run-clang-tidy-14 || command -v run-clang-tidy)"

# Some product sources are compiled twice (tests/rt builds an -O2 copy of the RT modules);
# clang-tidy would analyse each once per compile command. Keep the first command per file,
# product files only.
db="${build}/tidy"
mkdir -p "${db}"
python3 - "${build}/compile_commands.json" "${db}/compile_commands.json" "${root}" <<'PY'
import json, re, sys
src, dst, root = sys.argv[1:4]
product = re.compile(re.escape(root) + r"/(kin|rt|hal|comms|firmware)/.*\.cpp$")
seen, keep = set(), []
for entry in json.load(open(src)):
    if product.match(entry["file"]) and entry["file"] not in seen:
        seen.add(entry["file"])
        keep.append(entry)
json.dump(keep, open(dst, "w"), indent=1)
print(f"tidy: {len(keep)} product sources")
PY

start=$(date +%s)
# run-clang-tidy always asks for colour, and each file reports how many warnings it
# suppressed (system headers): strip both so the CI log shows only the findings.
"${runner}" -quiet -j "${jobs}" -clang-tidy-binary "${tidy}" -p "${db}" \
  "${root}/(kin|rt|hal|comms|firmware)/.*\\.cpp$" 2>&1 |
  sed -u -e 's/\x1b\[[0-9;]*m//g' -e '/^[0-9]* warnings\? generated\.$/d' \
    -e '/^Suppressed [0-9]* warnings/d' -e '/^Use -header-filter=/d'
# pipefail: the status is run-clang-tidy's.
echo "tidy: clean in $(( $(date +%s) - start )) s"
