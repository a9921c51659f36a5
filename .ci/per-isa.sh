#!/usr/bin/env bash
# Runs the test suite once per Embree kernel family (isa=sse2, sse4.2, avx, avx2, avx512) that
# both this CPU and the linked Embree have, by setting RAYTREE_EMBREE_CONFIG, which the tests'
# Embree devices and the raytree binary they drive both read. Before each run it checks, from
# Embree's own verbose report, that Embree really runs that family (Embree accepts names it does
# not know and runs SSE2 instead; raytree refuses those, and this proves the others).
#
# usage: .ci/per-isa.sh LABEL RAYTREE_BINARY -- COMMAND...   (COMMAND: the test command)
# Prints one line per family: what ran (tests passed, Embree's version and kernels) or why it
# was skipped. Fails on the first family whose tests fail or whose kernels are not the ones
# asked for.
set -euo pipefail
label=$1
bin=$2
shift 2
[ "$1" = "--" ] && shift

flags=" $(grep -m1 '^flags' /proc/cpuinfo | cut -d: -f2 || true) "
model=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//' || true)
if [ "$flags" = "  " ]; then
  echo "   [$label] /proc/cpuinfo has no flags line: cannot tell which kernel families this CPU runs"
  exit 1
fi
# The Embree API the binary links (Embree 3's AVX2 family also needs RDRAND).
api=$("$bin" info --json 2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["embree_api"])' || true)
if [ -z "$api" ]; then
  echo "   [$label] '$bin info --json' failed: cannot run the per-family tests"
  "$bin" info 2>&1 | tail -5
  exit 1
fi
# The CPU features of each family, as Embree's sysinfo.h defines them (each includes the one
# before; lzcnt is /proc/cpuinfo's abm).
need_sse2="sse2"
need_sse4_2="$need_sse2 pni ssse3 sse4_1 sse4_2 popcnt"
need_avx="$need_sse4_2 avx"
need_avx2="$need_avx f16c avx2 fma bmi1 bmi2 abm"
[ "$api" = 3 ] && need_avx2="$need_avx2 rdrand"
need_avx512="$need_avx2 avx512f avx512dq avx512cd avx512bw avx512vl"
# Embree's target names in its verbose report.
target_of() {
  case $1 in sse2) echo SSE2 ;; sse4.2) echo SSE4.2 ;; avx) echo AVX ;; avx2) echo AVX2 ;; avx512) echo AVX512 ;; esac
}

ran=0
for isa in sse2 sse4.2 avx avx2 avx512; do
  var="need_${isa/./_}"
  missing=""
  for f in ${!var}; do
    case $flags in *" $f "*) ;; *) missing="$missing $f" ;; esac
  done
  if [ -n "$missing" ]; then
    echo "   [$label] isa=$isa: skipped: this CPU ($model) lacks$missing"
    continue
  fi
  # Embree's own report: the targets the configuration enables on this CPU ("(supported)")
  # and those compiled into the library ("(compile time enabled)"); it runs the widest of both.
  report=$(RAYTREE_EMBREE_CONFIG="isa=$isa,verbose=1" "$bin" info 2>&1) || {
    echo "   [$label] isa=$isa: raytree info failed:"
    echo "$report" | tail -5
    exit 1
  }
  supported=$(grep -m1 '(supported)' <<<"$report" | sed 's/.*Targets *: *//; s/(supported).*//' || true)
  compiled=$(grep -m1 '(compile time enabled)' <<<"$report" | sed 's/(compile time enabled).*//' || true)
  if [ -z "$supported" ] || [ -z "$compiled" ]; then
    echo "   [$label] isa=$isa: Embree's verbose report has no target lists (its format changed?):"
    head -20 <<<"$report"
    exit 1
  fi
  runs=""
  for t in SSE2 SSE4.2 AVX AVX2 AVX512; do
    case " $supported " in *" $t "*) case " $compiled " in *" $t "*) runs=$t ;; esac ;; esac
  done
  want=$(target_of "$isa")
  case " $compiled " in
    *" $want "*) ;;
    *)
      echo "   [$label] isa=$isa: skipped: this Embree has no $want kernels (compiled in:$compiled)"
      continue
      ;;
  esac
  if [ "$runs" != "$want" ]; then
    echo "   [$label] isa=$isa: Embree would run $runs kernels, not $want (supported: $supported)"
    exit 1
  fi
  kernels=$(grep -m1 -E '^Embree +[0-9]' <<<"$report" | sed -E 's/^Embree +//; s/; config.*//' || true)
  log=$(mktemp)
  start=$SECONDS
  if ! RAYTREE_EMBREE_CONFIG="isa=$isa" "$@" >"$log" 2>&1; then
    echo "   [$label] isa=$isa: FAILED; the failing tests:"
    grep -E "^test .* FAILED|panicked at|^error" "$log" | head -40
    tail -20 "$log"
    rm -f "$log"
    exit 1
  fi
  passed=$(grep -E '^test result: ok\.' "$log" | awk '{s += $4} END {print s + 0}' || true)
  rm -f "$log"
  echo "   [$label] isa=$isa: ran, $passed tests passed in $((SECONDS - start)) s; Embree's report: runs $runs kernels; raytree info: $kernels"
  ran=$((ran + 1))
done
if [ "$ran" -eq 0 ]; then
  echo "   [$label] no kernel family could run"
  exit 1
fi
