#!/bin/bash
# Joins the tiles render.sbatch wrote (OUT_DIR/tile-0.exr ... tile-(N-1).exr) into the full
# frame with `raytree merge`, which checks that the parts belong to one render and cover the
# frame exactly once. Submit it after the tile array, so it starts only if every tile succeeded:
#
#   RAYTREE=/shared/bin/raytree TILES=8 OUT_DIR=/shared/shot/bunny.parts \
#     OUT=/shared/shot/bunny.exr sbatch --export=ALL --dependency=afterok:<array job id> merge.sbatch
#
# Environment: RAYTREE (default: raytree on PATH), TILES, OUT_DIR (the parts), OUT (the full
# frame, .exr). The parts are kept (delete OUT_DIR once OUT is checked).
#SBATCH --job-name=raytree-merge
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
#SBATCH --output=raytree-merge-%j.out
set -euo pipefail

fail() {
  echo "merge.sbatch: $*" >&2
  exit 2
}
need() {
  [ -n "${!1:-}" ] || fail "$1 is not set (pass it with sbatch --export; see the top of this script)"
}

need TILES
need OUT_DIR
need OUT
[[ $TILES =~ ^[1-9][0-9]*$ ]] || fail "TILES=$TILES is not a positive integer"
RAYTREE=${RAYTREE:-$(command -v raytree || true)}
[ -n "$RAYTREE" ] || fail "RAYTREE is not set and there is no raytree on PATH"
[ -x "$RAYTREE" ] || fail "RAYTREE=$RAYTREE is not an executable file on $(hostname)"

parts=()
missing=()
for ((i = 0; i < TILES; i++)); do
  p=$OUT_DIR/tile-$i.exr # the names render.sbatch writes
  [ -f "$p" ] || missing+=("$i")
  parts+=("$p")
done
[ ${#missing[@]} -eq 0 ] ||
  fail "tiles ${missing[*]} of $TILES are missing in $OUT_DIR (re-run them: sbatch --array=K render.sbatch)"

mkdir -p "$(dirname -- "$OUT")"
echo "merge.sbatch: job ${SLURM_JOB_ID:-?} on $(hostname): $RAYTREE merge ($TILES parts in $OUT_DIR) -o $OUT"
start=$(date +%s.%N)
status=0
"$RAYTREE" merge "${parts[@]}" -o "$OUT" || status=$?
echo "merge.sbatch: exit $status after $(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }') s"
exit "$status"
