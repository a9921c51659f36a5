#!/usr/bin/env bash
# Submits a raytree render to Slurm with the job scripts beside this file.
#
#   submit.sh tiles  SCENE N         OUT.exr      [render options...]
#       one frame as N tiles (a job array of N tasks, render.sbatch), then merge.sbatch, which
#       starts only once every tile has succeeded (--dependency=afterok:<array job>); the parts
#       go to OUT.parts/ beside OUT (OUT without .exr, plus .parts)
#   submit.sh frames SCENE A-B[:STEP] OUT_PATTERN [render options...]
#       frames A, A+STEP, ..., up to B of the scene's animation, one task each (array index =
#       frame number − A, so frames past Slurm's MaxArraySize fit); OUT_PATTERN has a run of
#       '#' for the zero-padded frame number (shot.####.exr)
#
# Render options are raytree render's (--width 1920 --height 1080 --spp 16 --fps 24 -q ...),
# the same for every task; none may contain whitespace, and -o, --tile, --frame, --frames and
# --preview are set by the recipe. The jobs run in the log directory: give files in options
# (--environment sky.hdr) as absolute paths on the shared filesystem. Environment:
#   RAYTREE        the raytree binary (default: raytree on PATH), on a path every node sees
#   CPUS_PER_TASK  CPUs per render task (default: render.sbatch's --cpus-per-task=2)
#   MAX_TASKS      at most this many tasks of the array running at once (sbatch --array=...%K)
#   LOG_DIR        where the jobs' logs go (default: logs/ beside OUT)
# and sbatch's own input variables (SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_TIMELIMIT, ...).
# SCENE, OUT and RAYTREE are made absolute here; all three must be on the shared filesystem.
#
# Prints the job ids on stdout, one `name=id` a line (render_job=..., merge_job=...), and on
# stderr what was submitted and how to watch it and re-run a task.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)
usage() {
  { echo usage:; sed -n '4,12p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; } >&2
  exit 2
}
fail() {
  echo "submit.sh: $*" >&2
  exit 2
}
[ $# -ge 4 ] || usage
mode=$1
scene=$2
range=$3
out=$4
shift 4
case "$mode" in tiles | frames) ;; *) usage ;; esac

command -v sbatch >/dev/null 2>&1 || fail "sbatch not found (is this a Slurm submit host? locally: local-cluster.sh start DIR)"
raytree=${RAYTREE:-$(command -v raytree || true)}
[ -n "$raytree" ] || fail "set RAYTREE to the raytree binary (none on PATH)"
raytree=$(realpath -e -- "$raytree") || fail "RAYTREE=$RAYTREE does not exist"
[ -x "$raytree" ] || fail "$raytree is not executable"
scene=$(realpath -e -- "$scene") || fail "scene $2 does not exist"
out=$(realpath -m -- "$out")

for a in "$@"; do
  [[ $a =~ [[:space:]] ]] && fail "render option '$a' contains whitespace (render.sbatch splits RENDER_ARGS at whitespace)"
  case "$a" in
    -o | --output | --output=* | --tile | --tile=* | --frame | --frame=* | --frames | --frames=* | --preview | --preview=*)
      fail "$a is set by the recipe, not a render option here" ;;
  esac
done
render_args="$*"

log_dir=$(realpath -m -- "${LOG_DIR:-$(dirname -- "$out")/logs}")
mkdir -p "$log_dir" # Slurm does not create it: a job whose log directory is missing fails silently
throttle=""
if [ -n "${MAX_TASKS:-}" ]; then
  [[ $MAX_TASKS =~ ^[1-9][0-9]*$ ]] || fail "MAX_TASKS=$MAX_TASKS is not a positive integer"
  throttle=%$MAX_TASKS
fi
cpus=()
if [ -n "${CPUS_PER_TASK:-}" ]; then
  [[ $CPUS_PER_TASK =~ ^[1-9][0-9]*$ ]] || fail "CPUS_PER_TASK=$CPUS_PER_TASK is not a positive integer"
  cpus=(--cpus-per-task="$CPUS_PER_TASK")
fi

# sbatch --parsable prints "jobid" or "jobid;cluster".
job_id() { local s; s=$(cat); echo "${s%%;*}"; }
q() { printf '%q' "$1"; }

case "$mode" in
  tiles)
    [[ $range =~ ^[1-9][0-9]*$ ]] || fail "tiles: N=$range is not a positive integer"
    tiles=$range
    [[ $out == *.exr ]] || fail "tiles: OUT=$out should end in .exr"
    parts=${out%.exr}.parts
    mkdir -p "$parts"
    vars=(MODE=tiles "RAYTREE=$raytree" "SCENE=$scene" "TILES=$tiles" "OUT_DIR=$parts" "RENDER_ARGS=$render_args")
    render_id=$(env -u FPS "${vars[@]}" sbatch --parsable --export=ALL --array="0-$((tiles - 1))$throttle" \
      --chdir="$log_dir" --output="$log_dir/render-%A_%a.out" ${cpus[@]+"${cpus[@]}"} \
      "$here/render.sbatch" | job_id)
    # --kill-on-invalid-dep: if a tile fails, the merge is cancelled instead of waiting forever.
    merge_vars=("RAYTREE=$raytree" "TILES=$tiles" "OUT_DIR=$parts" "OUT=$out")
    merge_id=$(env "${merge_vars[@]}" sbatch --parsable --export=ALL \
      --dependency="afterok:$render_id" --kill-on-invalid-dep=yes \
      --chdir="$log_dir" --output="$log_dir/merge-%j.out" "$here/merge.sbatch" | job_id)
    {
      echo "submit.sh: render job array $render_id: $tiles tiles of $scene -> $parts/tile-I.exr"
      echo "submit.sh: merge job $merge_id (starts when all of $render_id succeeded) -> $out"
      echo "submit.sh: logs in $log_dir; watch: squeue -j $render_id,$merge_id"
      echo "submit.sh: to re-run tile K alone, then merge again (replace <new id>):"
      printf '  '; for v in "${vars[@]}"; do printf '%s=%s ' "${v%%=*}" "$(q "${v#*=}")"; done
      echo "sbatch --export=ALL --array=K --chdir=$(q "$log_dir") --output=$(q "$log_dir/render-%A_%a.out") ${cpus[*]:+${cpus[*]} }$(q "$here/render.sbatch")"
      printf '  '; for v in "${merge_vars[@]}"; do printf '%s=%s ' "${v%%=*}" "$(q "${v#*=}")"; done
      echo "sbatch --export=ALL --dependency=afterok:<new id> --chdir=$(q "$log_dir") --output=$(q "$log_dir/merge-%j.out") $(q "$here/merge.sbatch")"
    } >&2
    echo "render_job=$render_id"
    echo "merge_job=$merge_id"
    ;;
  frames)
    [[ $range =~ ^([0-9]+)(-([0-9]+)(:([1-9][0-9]*))?)?$ ]] ||
      fail "frames: '$range' is not A-B[:STEP] (e.g. 0-96:4)"
    first=${BASH_REMATCH[1]}
    last=${BASH_REMATCH[3]:-$first}
    ((10#$last >= 10#$first)) || fail "frames: $range ends before it starts"
    [[ ${out##*/} == *'#'* ]] || fail "frames: OUT_PATTERN=$out needs a run of '#' in its file name (shot.####.exr)"
    mkdir -p "$(dirname -- "$out")"
    # Array index I is frame A + I: Slurm refuses indices above MaxArraySize − 1 (1000 by
    # default), and sequences are often numbered from 1001.
    span=$((10#$last - 10#$first))
    step=${BASH_REMATCH[5]:-1}
    vars=(MODE=frames "RAYTREE=$raytree" "SCENE=$scene" "OUT=$out" "FIRST=$((10#$first))" "RENDER_ARGS=$render_args")
    render_id=$(env -u FPS "${vars[@]}" sbatch --parsable --export=ALL --array="0-$span:$step$throttle" \
      --chdir="$log_dir" --output="$log_dir/frame-%A_%a.out" ${cpus[@]+"${cpus[@]}"} \
      "$here/render.sbatch" | job_id)
    {
      echo "submit.sh: render job array $render_id: frames $range of $scene -> $out"
      echo "submit.sh: logs in $log_dir; watch: squeue -j $render_id"
      echo "submit.sh: to re-run frame F alone (array index F − $((10#$first))):"
      printf '  '; for v in "${vars[@]}"; do printf '%s=%s ' "${v%%=*}" "$(q "${v#*=}")"; done
      echo "sbatch --export=ALL --array=\$((F - $((10#$first)))) --chdir=$(q "$log_dir") --output=$(q "$log_dir/frame-%A_%a.out") ${cpus[*]:+${cpus[*]} }$(q "$here/render.sbatch")"
    } >&2
    echo "render_job=$render_id"
    ;;
  *) usage ;;
esac
