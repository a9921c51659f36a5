#!/usr/bin/env bash
# A real single-node Slurm cluster on this machine, for trying the recipes beside this file (and
# for CI): one slurmctld, one slurmd (node "localhost") and their own munged, all configured,
# run and logged inside STATE_DIR, without systemd or cgroups.
#
#   local-cluster.sh start  STATE_DIR   install what is missing, write the config, start the
#                                       daemons, wait until the node is idle, print the
#                                       `export SLURM_CONF=...` line for the shell that submits
#   local-cluster.sh status STATE_DIR   the daemons' pids and the node's state (exit 3: not running)
#   local-cluster.sh stop   STATE_DIR   cancel every job, wait for the node to finish them, stop
#                                       the three daemons this script started (by their pid files
#                                       in STATE_DIR) and nothing else
#
# Everything lives in STATE_DIR: slurm.conf, the munge key and socket, Slurm's state and spool
# directories, pid files and logs (log/). Nothing is written to /etc, /run or /var, so it runs
# beside a system Slurm or munge without touching them. Debian/Ubuntu (apt-get, with sudo when
# not root). The daemons run as the calling user (SlurmUser=root when root); jobs then run as
# that user too.
set -euo pipefail

usage() {
  echo "usage: $0 start|stop|status STATE_DIR" >&2
  exit 2
}
[ $# -eq 2 ] || usage
cmd=$1
case "$cmd" in start | stop | status) ;; *) usage ;; esac
if [ ! -d "$2" ]; then
  case "$cmd" in
    start) mkdir -p "$2" ;;
    stop) exit 0 ;;
    status) echo "no cluster in $2" && exit 3 ;;
  esac
fi
state=$(cd "$2" && pwd -P)

conf=$state/slurm.conf
munge_dir=$state/munge
socket=$munge_dir/munge.socket
export SLURM_CONF=$conf

say() { echo "local-cluster: $*" >&2; }
die() {
  say "$*"
  exit 1
}

# --- pids -----------------------------------------------------------------------------------
# A daemon is "ours" when the pid in its pid file is alive and its command line names this
# STATE_DIR (every daemon is started with a path inside it), so a stale pid file whose pid was
# reused by another process is never signalled.
pid_of() { # NAME -> prints the pid of our daemon NAME (munged, slurmctld, slurmd) or fails
  local f=$state/run/$1.pid pid
  [ -s "$f" ] || return 1
  pid=$(tr -dc '0-9' <"$f")
  [ -n "$pid" ] && [ -r "/proc/$pid/cmdline" ] || return 1
  tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null | grep -qF -- "$state/" || return 1
  [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$1" ] || return 1
  echo "$pid"
}

running() { # PID: alive and not a zombie (a daemon's exit is reaped by pid 1, maybe late)
  kill -0 "$1" 2>/dev/null && [ "$(awk '{ print $3 }' "/proc/$1/stat" 2>/dev/null)" != Z ]
}

node_state() { timeout 5 sinfo -h -n localhost -o %T 2>/dev/null | head -1 || true; }

# --- install --------------------------------------------------------------------------------
install_missing() {
  local need=() c
  for c in slurmctld slurmd sbatch squeue scontrol scancel sinfo; do
    command -v "$c" >/dev/null 2>&1 || { need=(slurm-wlm); break; }
  done
  command -v munged >/dev/null 2>&1 || need+=(munge)
  [ ${#need[@]} -eq 0 ] && return 0
  command -v apt-get >/dev/null 2>&1 || die "please install ${need[*]} (Slurm and MUNGE) with your package manager"
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo=sudo
  say "installing ${need[*]}"
  local t0=$SECONDS
  timeout 300 $sudo apt-get update -qq
  # slurm-wlm's recommends are ~30 optional plugin and -dev packages; the daemons, clients and
  # the plugins used here (slurm-wlm-basic-plugins) are its dependencies.
  DEBIAN_FRONTEND=noninteractive timeout 600 $sudo apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
  say "installed in $((SECONDS - t0)) s"
}

# --- ports ----------------------------------------------------------------------------------
port_listening() { # PORT: is anything listening on TCP PORT (IPv4 or IPv6)?
  local hex
  hex=$(printf '%04X' "$1")
  local tables=() t
  # /proc/net/tcp6 is missing where IPv6 is off: awk must read only the tables there are.
  for t in /proc/net/tcp /proc/net/tcp6; do [ -r "$t" ] && tables+=("$t"); done
  [ ${#tables[@]} -gt 0 ] || return 1
  awk -v p=":$hex" 'NR > 1 && $4 == "0A" && substr($2, length($2) - 4) == p { found = 1 } END { exit !found }' \
    "${tables[@]}" 2>/dev/null
}
pick_ports() { # two consecutive free ports, away from Slurm's defaults (6817/6818)
  local p
  for ((p = 26817; p < 27817; p += 2)); do
    if ! port_listening "$p" && ! port_listening $((p + 1)); then
      ctld_port=$p
      slurmd_port=$((p + 1))
      return 0
    fi
  done
  die "no two free TCP ports in 26817-27817"
}

# --- config ---------------------------------------------------------------------------------
write_config() {
  local cpus mem_mb
  cpus=$(nproc)
  # RealMemory must not exceed what slurmd finds, or the node is marked invalid: 95 % of it.
  mem_mb=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.95 }' /proc/meminfo)
  pick_ports
  mkdir -p "$state"/{ctld,spool,run,log} "$munge_dir"
  cat >"$conf" <<EOF
# Written by deploy/slurm/local-cluster.sh: a single-node cluster in $state
ClusterName=raytree-local
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$(id -un)
SlurmdUser=$(id -un)
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/run/slurmctld.pid
SlurmdPidFile=$state/run/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups (containers, no systemd): processes are tracked by their parent pids.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SwitchType=switch/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
# A cancelled job gets SIGKILL 2 s after SIGTERM (default 30 s), so stop is quick.
KillWait=2
# Pending batch jobs are scheduled every second (default every 3 s): array tasks on a node with
# room for one at a time start ~1 s apart instead of ~3.
SchedulerParameters=batch_sched_delay=0
# Clients give up on an unreachable daemon after 3 s rather than 10.
MessageTimeout=3
MailProg=/bin/true
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
}

# --- start ----------------------------------------------------------------------------------
# The daemons get /dev/null and files in log/ for their standard streams: one that kept the
# caller's stdout open would hang every `$(local-cluster.sh start ...)`.
start_munged() {
  # munged refuses a socket directory that others cannot enter (mktemp -d makes 0700 ones)
  # and key files others can read.
  chmod 0755 "$state" "$munge_dir"
  if [ ! -s "$munge_dir/munge.key" ]; then
    if command -v mungekey >/dev/null 2>&1; then
      mungekey --create --keyfile="$munge_dir/munge.key"
    else
      dd if=/dev/urandom of="$munge_dir/munge.key" bs=1024 count=1 status=none
    fi
  fi
  chmod 0400 "$munge_dir/munge.key"
  munged --socket="$socket" --key-file="$munge_dir/munge.key" \
    --pid-file="$state/run/munged.pid" --log-file="$state/log/munged.log" \
    --seed-file="$munge_dir/munged.seed" </dev/null >>"$state/log/munged.out" 2>&1 ||
    { tail -5 "$state/log/munged.log" >&2 2>/dev/null; return 1; }
  wait_for "munged's socket" 10 test -S "$socket"
}

wait_for() { # WHAT SECONDS COMMAND...: poll COMMAND every 0.1 s until SECONDS have passed
  # A deadline in seconds, not a count of polls: a Slurm client asking a dead controller
  # retries for MessageTimeout, so each poll can take seconds.
  local what=$1 secs=$2 deadline
  shift 2
  deadline=$((SECONDS + secs))
  while [ "$SECONDS" -lt "$deadline" ]; do
    "$@" >/dev/null 2>&1 && return 0
    sleep 0.1
  done
  say "timed out after ${secs} s waiting for $what"
  return 1
}

node_idle() { [ "$(node_state)" = idle ]; }

start() {
  if pid_of slurmctld >/dev/null && pid_of slurmd >/dev/null && pid_of munged >/dev/null; then
    say "already running in $state"
    echo "export SLURM_CONF=$conf"
    return 0
  fi
  # Half-started leftovers of an earlier attempt: stop them first.
  stop_daemons
  install_missing
  local t0
  t0=$(date +%s.%N)
  write_config
  if ! start_munged ||
    ! slurmctld -f "$conf" </dev/null >>"$state/log/slurmctld.out" 2>&1 ||
    ! wait_for "slurmctld" 10 timeout 5 sinfo -h ||
    ! slurmd -f "$conf" -N localhost </dev/null >>"$state/log/slurmd.out" 2>&1 ||
    ! wait_for "the node to be idle" 30 node_idle; then
    say "start failed; the logs in $state/log:"
    local l
    for l in "$state"/log/*.log; do
      [ -f "$l" ] && { echo "--- $l" >&2; tail -20 "$l" >&2; }
    done
    sinfo >&2 2>/dev/null || true
    stop_daemons
    exit 1
  fi
  say "node localhost idle ($(nproc) CPUs; slurmctld port $ctld_port, slurmd port $slurmd_port)" \
    "in $(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }') s"
  echo "export SLURM_CONF=$conf"
}

# --- stop -----------------------------------------------------------------------------------
stop_daemons() { # SIGTERM our daemons (the two Slurm ones together, then munged), SIGKILL after 10 s
  local ok=0
  stop_group slurmd slurmctld || ok=1
  stop_group munged || ok=1
  return $ok
}
stop_group() { # NAME...: fails if one of them survives SIGKILL
  local n pid i pids=() alive=()
  for n in "$@"; do
    pid=$(pid_of "$n") || continue
    kill -TERM "$pid" 2>/dev/null && pids+=("$pid")
  done
  for ((i = 0; i < 100; i++)); do
    alive=()
    for pid in ${pids[@]+"${pids[@]}"}; do running "$pid" && alive+=("$pid"); done
    [ ${#alive[@]} -eq 0 ] && break
    sleep 0.1
  done
  for pid in ${alive[@]+"${alive[@]}"}; do
    say "pid $pid ignored SIGTERM for 10 s: SIGKILL"
    kill -KILL "$pid" 2>/dev/null || true
  done
  sleep_until_gone ${alive[@]+"${alive[@]}"} || return 1
  for n in "$@"; do rm -f "$state/run/$n.pid"; done
}
sleep_until_gone() { # PID...: wait up to 2 s for them to be gone; fails (naming them) if not
  local i pid left=("$@")
  for ((i = 0; i < 20 && ${#left[@]} > 0; i++)); do
    sleep 0.1
    left=()
    for pid in "$@"; do running "$pid" && left+=("$pid"); done
  done
  [ ${#left[@]} -eq 0 ] || { say "still running after SIGKILL: ${left[*]}"; return 1; }
}

cancel_jobs() {
  # slurmd does not kill running jobs when it stops (their slurmstepd go on): cancel every job
  # first and wait until none is left and the node has finished cleaning up after them.
  pid_of slurmctld >/dev/null || return 0
  local jobs
  # A controller that cannot answer (munged gone, wedged) must not stop the stop.
  jobs=$(timeout 10 squeue -h -o %A 2>/dev/null | sort -u | tr '\n' ' ' || true)
  [ -n "${jobs// /}" ] || return 0
  say "cancelling jobs $jobs"
  # shellcheck disable=SC2086
  scancel $jobs || true
  wait_for "the cancelled jobs to end" 30 no_jobs_left || true
}
no_jobs_left() {
  [ -z "$(timeout 5 squeue -h -o %A 2>/dev/null || true)" ] || return 1
  case "$(node_state)" in *completing* | *mix* | *alloc*) return 1 ;; esac
}

stop() {
  cancel_jobs
  stop_daemons || die "could not stop every daemon (pid files kept in $state/run)"
  say "stopped (state and logs kept in $state)"
}

status() {
  local n pid up=0
  for n in munged slurmctld slurmd; do
    if pid=$(pid_of "$n"); then
      echo "$n: running, pid $pid"
      up=$((up + 1))
    else
      echo "$n: not running"
    fi
  done
  if [ $up -eq 3 ]; then
    echo "node localhost: $(node_state)"
    echo "export SLURM_CONF=$conf"
    return 0
  fi
  return 3
}

case "$cmd" in
  start) start ;;
  stop) stop ;;
  status) status ;;
esac
