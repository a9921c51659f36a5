#!/usr/bin/env bash
# CI: the Slurm recipes in deploy/slurm/ on a real single-node Slurm (slurmctld + slurmd +
# munged, started by deploy/slurm/local-cluster.sh in a temporary directory and stopped on any
# exit). Through the recipes' own submit.sh it renders
#   (a) the Stanford bunny as 4 tiles (a 4-task job array) merged by a job that depends on them,
#   (b) 4 frames (0, 8, 16, 24 at 24 fps) of InterpolationTest's "Linear Scale" animation
#       (--animation 1: its four frames all differ; in animation 0, a step one, frames 0, 8 and
#       24 look the same, so a task rendering the wrong frame could pass), one array task each,
# then renders the same in one process (one full render; one --frames 0..24:8 sequence) and
# requires every pair to be bit-identical in every channel of every part, prints the wall times,
# stops the cluster and checks that none of the daemons it started is left.
#
# usage: .ci/slurm-stage.sh RAYTREE_BINARY     (e.g. target/debug/raytree)
set -euo pipefail
export CI=true
cd "$(dirname "$0")/.."
[ $# -eq 1 ] || {
  echo "usage: $0 RAYTREE_BINARY" >&2
  exit 2
}
exec </dev/null # nothing here reads input; apt-get and the daemons get none either
command -v oiiotool >/dev/null 2>&1 || {
  echo "   oiiotool is missing: ./setup.sh --judges installs it (openimageio-tools)" >&2
  exit 1
}
bin=$(realpath -e -- "$1")
[ -x "$bin" ] || {
  echo "   $bin is not executable" >&2
  exit 2
}
recipes=$PWD/deploy/slurm
bunny=$PWD/scenes/obj/stanford-bunny/stanford-bunny.obj
anim=$PWD/scenes/gltf/InterpolationTest/glTF/InterpolationTest.gltf
size=(--width 320 --height 240 -q)
timeout_s=300

now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.2f", b - a }'; }
stage_start=$(now)

# --- the cluster, stopped on every exit -------------------------------------------------------
state=$(mktemp -d /tmp/raytree-slurm-state.XXXXXX)
work=$(mktemp -d /tmp/raytree-slurm-work.XXXXXX)
cluster_up=0
steps_before=$(pgrep -x slurmstepd | sort || true)
cleanup() {
  local rc=$?
  trap - EXIT
  if [ "$cluster_up" = 1 ]; then
    "$recipes/local-cluster.sh" stop "$state" || rc=1
  fi
  if [ "$rc" -eq 0 ]; then
    rm -rf "$state" "$work"
  else
    echo "   (kept for a look: cluster state and logs in $state, renders in $work)"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

echo "   starting the cluster in $state"
cluster_up=1
t=$(now)
line=$("$recipes/local-cluster.sh" start "$state")
echo "   $line (install if needed + start: $(since "$t") s)"
export SLURM_CONF=${line#export SLURM_CONF=}
[ "$SLURM_CONF" = "$state/slurm.conf" ] || {
  echo "   unexpected output from local-cluster.sh start: $line"
  exit 1
}
daemon_pids=$("$recipes/local-cluster.sh" status "$state" | awk '/: running, pid / { print $NF }' | tr '\n' ' ')
echo "   daemons: $("$recipes/local-cluster.sh" status "$state" | grep -E 'pid|node' | paste -sd ';' | sed 's/;/; /g')"

# --- waiting for jobs -------------------------------------------------------------------------
print_logs() { # LOG_DIR
  local f
  for f in "$1"/*.out; do
    [ -f "$f" ] && { echo "   --- $f"; sed 's/^/   | /' "$f"; }
  done
  for f in "$state"/log/slurmctld.log "$state"/log/slurmd.log; do
    echo "   --- $f (last 30 lines)"
    tail -30 "$f" | sed 's/^/   | /'
  done
}
show_jobs() { # JOB_ID...: state, reason and exit code of each task (scontrol takes one id at a time)
  local j
  for j in "$@"; do
    scontrol -o show job "$j" | awk '{ o = ""; for (i = 1; i <= NF; i++)
      if ($i ~ /^(JobId|ArrayJobId|ArrayTaskId|JobState|Reason|ExitCode)=/) o = o " " $i; print "   |" o }' || true
  done
}
# Polls squeue every 0.25 s (sbatch --wait polls at 2, 8, 32 s) until every task of the jobs has
# ended, printing the states whenever they change; fails unless all of them COMPLETED.
wait_jobs() { # LABEL LOG_DIR JOB_ID...
  local label=$1 logs=$2 t0 last="" cur ids
  shift 2
  ids=$(
    IFS=,
    echo "$*"
  )
  t0=$(now)
  while :; do
    cur=$(timeout 10 squeue -h -r -t all -j "$ids" -o '%i %T' | sort -V | awk '{ printf "%s%s %s", sep, $1, $2; sep = ", " }') || {
      echo "   [$label] squeue failed"
      return 1
    }
    if [ "$cur" != "$last" ]; then
      echo "   [$label $(since "$t0") s] $cur"
      last=$cur
    fi
    if ! grep -qE 'PENDING|CONFIGURING|RUNNING|COMPLETING|SUSPENDED|REQUEUE|RESIZING|STAGE_OUT|SIGNALING' <<<"$cur"; then
      break
    fi
    if awk -v a="$t0" -v b="$(now)" -v m="$timeout_s" 'BEGIN { exit !(b - a > m) }'; then
      echo "   [$label] not done after $timeout_s s"
      show_jobs "$@"
      print_logs "$logs"
      return 1
    fi
    sleep 0.25
  done
  # Every task must have COMPLETED (exit 0); anything else (FAILED, CANCELLED, TIMEOUT, ...) fails.
  if [ -n "$(tr ',' '\n' <<<"$cur" | grep -v ' COMPLETED$' || true)" ]; then
    echo "   [$label] not every job completed"
    show_jobs "$@"
    print_logs "$logs"
    return 1
  fi
}

# --- comparing images bit for bit -------------------------------------------------------------
# 1. oiiotool --diff with every threshold 0 and -a (without -a it compares the first subimage of
#    a multi-part file only and says PASS): any pixel of any channel of any part that differs
#    at all, including inf against a number, fails.
# 2. It cannot see NaN (a NaN difference never exceeds a threshold: NaN against 0 "PASS"es), nor
#    channels one file has and the other does not: so both files are also rewritten by oiiotool
#    with their metadata erased (raytree's timings differ from run to run) and without
#    compression, and the two rewrites must be byte-identical: the same parts, channels, types,
#    data and display windows and pixel bits. (Single-part files with mixed types are rewritten
#    as float: exact for raytree's half and float channels, and u32 ids up to 2^24.)
same_image() { # A B: both checks; prints the reason on failure
  local a=$1 b=$2 report na nb
  if ! report=$(oiiotool -a --fail 0 --failpercent 0 --hardfail 0 --warn 0 --warnpercent 0 \
    --hardwarn 0 "$a" "$b" --diff 2>&1); then
    echo "$report" | sed 's/^/   | /'
    return 1
  fi
  # (Callers use this in `if` and `||`, where set -e is off: every step checks itself.)
  na=$work/cmp/a.exr
  nb=$work/cmp/b.exr
  mkdir -p "$work/cmp" && rm -f "$na" "$nb" || return 1
  oiiotool -a "$a" --nosoftwareattrib --eraseattrib '.*' --sattrib DateTime 0 \
    --compression none -o "$na" || return 1
  oiiotool -a "$b" --nosoftwareattrib --eraseattrib '.*' --sattrib DateTime 0 \
    --compression none -o "$nb" || return 1
  if ! cmp -s "$na" "$nb"; then
    echo "   | oiiotool --diff passed, but the pixel data, channels or windows differ"
    echo "   | $(cmp "$na" "$nb" 2>&1 || true)"
    return 1
  fi
}
compare() { # LABEL A B
  if same_image "$2" "$3"; then
    echo "   identical: $1"
  else
    echo "   DIFFERENT: $1 ($2 vs $3)"
    return 1
  fi
}

# --- (a) tiles + merge ------------------------------------------------------------------------
echo "   (a) $(basename "$bunny") ${size[*]} as 4 tiles and a merge (submit.sh tiles)"
t=$(now)
ids=$(RAYTREE=$bin LOG_DIR=$work/slurm/logs "$recipes/submit.sh" tiles "$bunny" 4 "$work/slurm/bunny.exr" "${size[@]}" 2>"$work/submit-tiles.txt") || {
  cat "$work/submit-tiles.txt"
  exit 1
}
render_job=$(sed -n 's/^render_job=//p' <<<"$ids")
merge_job=$(sed -n 's/^merge_job=//p' <<<"$ids")
echo "   submitted: render array $render_job, merge $merge_job (afterok:$render_job)"
wait_jobs tiles "$work/slurm/logs" "$render_job" "$merge_job"
tiles_wall=$(since "$t")

# --- (b) frames -------------------------------------------------------------------------------
echo "   (b) $(basename "$anim") ${size[*]} --animation 1, frames 0-24:8 at 24 fps, a task each (submit.sh frames)"
t=$(now)
ids=$(RAYTREE=$bin LOG_DIR=$work/slurm/logs "$recipes/submit.sh" frames "$anim" 0-24:8 "$work/slurm/frames/shot.####.exr" --animation 1 --fps 24 "${size[@]}" 2>"$work/submit-frames.txt") || {
  cat "$work/submit-frames.txt"
  exit 1
}
frames_job=$(sed -n 's/^render_job=//p' <<<"$ids")
echo "   submitted: render array $frames_job"
wait_jobs frames "$work/slurm/logs" "$frames_job"
frames_wall=$(since "$t")

# --- the same in one process --------------------------------------------------------------------
mkdir -p "$work/single/frames"
t=$(now)
"$bin" render "$bunny" "${size[@]}" -o "$work/single/bunny.exr"
single_wall=$(since "$t")
t=$(now)
"$bin" render "$anim" --animation 1 --frames 0..24:8 --fps 24 "${size[@]}" -o "$work/single/frames/shot.####.exr"
sequence_wall=$(since "$t")

failed=0
compare "4 tiles merged = one render" "$work/slurm/bunny.exr" "$work/single/bunny.exr" || failed=1
for f in 0000 0008 0016 0024; do
  compare "frame $f of the array = frame $f of the sequence" \
    "$work/slurm/frames/shot.$f.exr" "$work/single/frames/shot.$f.exr" || failed=1
done
# The comparison must tell different images apart, and the four frames must all differ (else a
# task that rendered the wrong frame would pass).
for a in 0000 0008 0016; do
  for b in 0008 0016 0024; do
    [[ $a < $b ]] || continue
    if same_image "$work/single/frames/shot.$a.exr" "$work/single/frames/shot.$b.exr" >/dev/null; then
      echo "   frames $a and $b compare identical: the frame check proves nothing"
      failed=1
    fi
  done
done
[ "$failed" -eq 1 ] || echo "   (and the comparison tells each of the four frames from the others)"

echo "   wall time, Slurm (submit to last job done; $(nproc) CPUs, 2 per task) vs one process:"
printf '     %-28s %7s s   %7s s\n' "bunny, 4 tiles + merge" "$tiles_wall" "$single_wall"
printf '     %-28s %7s s   %7s s\n' "InterpolationTest, 4 frames" "$frames_wall" "$sequence_wall"
[ "$failed" -eq 0 ] || {
  print_logs "$work/slurm/logs"
  exit 1
}

# --- stop, and nothing of ours is left --------------------------------------------------------
t=$(now)
"$recipes/local-cluster.sh" stop "$state"
cluster_up=0
echo "   cluster stopped in $(since "$t") s"
left=()
for p in $daemon_pids; do
  # (A zombie, exited and not yet reaped by pid 1, is not running.)
  kill -0 "$p" 2>/dev/null && [ "$(awk '{ print $3 }' "/proc/$p/stat" 2>/dev/null)" != Z ] &&
    left+=("$p $(cat "/proc/$p/comm" 2>/dev/null)")
done
while read -r p; do
  [ -n "$p" ] && left+=("$p slurmstepd")
done < <(comm -13 <(echo "$steps_before") <(pgrep -x slurmstepd | sort || true))
if [ ${#left[@]} -gt 0 ]; then
  echo "   still running after stop: ${left[*]}"
  exit 1
fi
echo "   no slurmctld, slurmd, munged or slurmstepd of this stage left"
echo "   stage took $(since "$stage_start") s"
