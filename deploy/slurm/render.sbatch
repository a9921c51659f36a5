#!/bin/bash
# One raytree render per task of a Slurm job array: a tile (horizontal band) of one frame, or
# one frame of an animation. submit.sh submits it; to submit it yourself:
#
#   # one frame in 8 tiles, parts into /shared/shot/bunny.parts/tile-I.exr (then merge.sbatch)
#   MODE=tiles RAYTREE=/shared/bin/raytree SCENE=/shared/scenes/bunny.obj TILES=8 \
#     OUT_DIR=/shared/shot/bunny.parts RENDER_ARGS="--width 1920 --height 1080 --spp 16" \
#     sbatch --export=ALL --array=0-7 render.sbatch
#
#   # frames 0, 4, ..., 96 (frame number = array index) into /shared/shot/frames/shot.0000.exr ...
#   MODE=frames RAYTREE=/shared/bin/raytree SCENE=/shared/scenes/anim.gltf FPS=24 \
#     OUT=/shared/shot/frames/shot.####.exr RENDER_ARGS="--width 1920 --height 1080" \
#     sbatch --export=ALL --array=0-96:4 render.sbatch
#
# Environment (exported to the job: --export=ALL, the default, passes the submitting shell's):
#   MODE         tiles | frames
#   RAYTREE      the raytree binary, at a path every compute node sees (default: raytree on PATH)
#   SCENE        the scene file, on the shared filesystem
#   tiles:  TILES    N, the number of tiles; the array must be --array=0-(N-1) (each index once)
#           OUT_DIR  shared directory the parts are written to, as tile-I.exr
#   frames: OUT      output pattern with a run of '#' in the file name, replaced by the frame
#                    number zero-padded to the run's length (shot.####.exr -> shot.0042.exr)
#           FPS      frames per second (optional; raytree's default is 24)
#           FIRST    the frame of array index 0 (default 0): task I renders frame FIRST + I,
#                    so sequences numbered past Slurm's MaxArraySize (1001) fit an array
#   RENDER_ARGS  further `raytree render` options, split at whitespace (so no value may contain
#                spaces; commas are fine), e.g. "--width 1920 --height 1080 --spp 16 -q".
#                Every task of one job must get the same ones (merge refuses mixed parts).
# Unless RENDER_ARGS has --threads, raytree renders on the CPUs Slurm gave the task
# (SLURM_CPUS_PER_TASK), not on every core of the node.
#
# Each task writes its file atomically (raytree renames a finished file into place), so a task
# that is re-run or killed never leaves a half-written part.
#SBATCH --job-name=raytree-render
#SBATCH --cpus-per-task=2
#SBATCH --ntasks=1
#SBATCH --output=raytree-render-%A_%a.out
set -euo pipefail

fail() {
  echo "render.sbatch: $*" >&2
  exit 2
}
need() { # NAME: fail unless the environment variable NAME is set and not empty
  [ -n "${!1:-}" ] || fail "$1 is not set (pass it with sbatch --export; see the top of this script)"
}

need MODE
need SCENE
[ -n "${SLURM_ARRAY_TASK_ID:-}" ] || fail "not a task of a job array: submit with sbatch --array=..."
task=$SLURM_ARRAY_TASK_ID
RAYTREE=${RAYTREE:-$(command -v raytree || true)}
[ -n "$RAYTREE" ] || fail "RAYTREE is not set and there is no raytree on PATH"
[ -x "$RAYTREE" ] || fail "RAYTREE=$RAYTREE is not an executable file on $(hostname)"
[ -r "$SCENE" ] || fail "SCENE=$SCENE is not readable on $(hostname)"

read -r -d "" -a args <<<"${RENDER_ARGS:-}" || true # no globbing, newlines split too
has_arg() { # OPTION: is OPTION (or OPTION=...) among RENDER_ARGS?
  local a
  for a in ${args[@]+"${args[@]}"}; do
    [[ $a == "$1" || $a == "$1="* ]] && return 0
  done
  return 1
}
threads=()
if ! has_arg --threads && [ -n "${SLURM_CPUS_PER_TASK:-}" ]; then
  threads=(--threads "$SLURM_CPUS_PER_TASK")
fi

case "$MODE" in
  tiles)
    need TILES
    need OUT_DIR
    [[ $TILES =~ ^[1-9][0-9]*$ ]] || fail "TILES=$TILES is not a positive integer"
    ((task < TILES)) || fail "array index $task is not a tile of TILES=$TILES (use --array=0-$((TILES - 1)))"
    mkdir -p "$OUT_DIR"
    out=$OUT_DIR/tile-$task.exr # merge.sbatch reads the same names
    what=(--tile "$task/$TILES")
    ;;
  frames)
    need OUT
    [[ ${FIRST:-0} =~ ^[0-9]+$ ]] || fail "FIRST=$FIRST is not a frame number"
    frame=$((10#${FIRST:-0} + task))
    name=${OUT##*/}
    [[ $name =~ ^(.*[^#]|)(#+)([^#]*)$ ]] ||
      fail "OUT=$OUT needs a run of '#' in its file name for the frame number (e.g. shot.####.exr)"
    # The last run of '#' in the file name becomes the frame number, zero-padded to the run's
    # length, as raytree's own --frames does.
    frame_name=$(printf '%s%0*d%s' "${BASH_REMATCH[1]}" "${#BASH_REMATCH[2]}" "$frame" "${BASH_REMATCH[3]}")
    if [[ $OUT == */* ]]; then out=${OUT%/*}/$frame_name; else out=$frame_name; fi
    mkdir -p "$(dirname -- "$out")"
    what=(--frame "$frame")
    if [ -n "${FPS:-}" ]; then
      has_arg --fps && fail "FPS=$FPS and --fps in RENDER_ARGS: give one of them"
      what+=(--fps "$FPS")
    fi
    ;;
  *) fail "MODE=$MODE: expected tiles or frames" ;;
esac

cmd=("$RAYTREE" render "$SCENE" "${what[@]}" ${threads[@]+"${threads[@]}"} ${args[@]+"${args[@]}"} -o "$out")
echo "render.sbatch: job ${SLURM_ARRAY_JOB_ID:-?}_$task on $(hostname), ${SLURM_CPUS_PER_TASK:-?} CPUs: ${cmd[*]}"
start=$(date +%s.%N)
status=0
"${cmd[@]}" || status=$?
echo "render.sbatch: exit $status after $(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }') s"
exit "$status"
