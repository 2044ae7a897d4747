#!/usr/bin/env bash
# A one-node Slurm on this machine, for the tests and for trying the Slurm recipe (README, "Batch runs"):
# munged, slurmctld and slurmd with a generated slurm.conf in a private state folder, the node's real
# cores and memory (slurmd -C), no cgroups, no accounting database (finished jobs go to a job-completion
# file that `sacct -c` reads). Everything it starts is stopped when it ends (done, Ctrl-C, SIGTERM, SIGHUP).
#
#   scripts/slurm-local.sh [--dir DIR] COMMAND [ARG...]   start, run COMMAND with SLURM_CONF set, stop;
#                                                          the exit status is COMMAND's
#   scripts/slurm-local.sh [--dir DIR]                    start, print SLURM_CONF, wait until stdin ends
#                                                          (Ctrl-D, or the writer closing it) or Ctrl-C
#
# DIR (default: a new folder under ${TMPDIR:-/tmp}, removed at the end) holds slurm.conf, the daemons'
# logs and state, and, once the node is idle, a file `ready` (on failure: `failed`, with the reason).
# Exit 3 when Slurm cannot start (the reason on stderr and in DIR/failed). Needs Debian's slurm-wlm and
# munge (scripts/setup-debian.sh); run as root, as the tests here are (the daemons run as the user who starts
# them, and slurmd as another user may be unable to start jobs). Only a SIGKILL of this script itself leaves
# the daemons running: their pids are in DIR/*.pid and DIR/munge/munged.pid.
set -uo pipefail

dir="" keep=0
user=$(id -un)
while [ $# -gt 0 ]; do
  case "$1" in
    --dir) [ $# -ge 2 ] || { echo "slurm-local: --dir needs a folder" >&2; exit 2; }; dir=$2; keep=1; shift 2 ;;
    --dir=*) dir=${1#--dir=}; keep=1; shift ;;
    -h|--help) sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --) shift; break ;;
    -*) echo "slurm-local: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done

if [ -z "$dir" ]; then
  dir=$(mktemp -d "${TMPDIR:-/tmp}/slurm-local.XXXXXX") || exit 3
fi
mkdir -p "$dir" && dir=$(cd "$dir" && pwd) || { echo "slurm-local: cannot use folder $dir" >&2; exit 3; }
rm -f "$dir/ready" "$dir/failed"

pids=()
# The process ids of the job steps this cluster runs (slurmstepd outlives slurmd by design), found by the
# SLURM_CONF they inherited from slurmd, and of everything below them.
steps_and_children() {
  local p all=() frontier=() next=()
  for p in $(pgrep -x slurmstepd 2>/dev/null); do
    tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qxF "SLURM_CONF=$dir/slurm.conf" && frontier+=("$p")
  done
  while [ ${#frontier[@]} -gt 0 ]; do
    all+=("${frontier[@]}")
    next=()
    for p in "${frontier[@]}"; do next+=($(pgrep -P "$p" 2>/dev/null)); done
    frontier=("${next[@]}")
  done
  echo "${all[@]}"
}
stop_all() {
  local p i
  # Jobs first, through the controller, so that their steps end as Slurm ends them.
  if [ ${#pids[@]} -ge 2 ] && kill -0 "${pids[1]}" 2>/dev/null; then
    scancel --quiet --user="$user" 2>/dev/null
    for _ in $(seq 100); do [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.1; done
  fi
  # slurmd, then the controller, then munged.
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    p=${pids[i]}
    kill -TERM "$p" 2>/dev/null
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$p" 2>/dev/null
    wait "$p" 2>/dev/null
  done
  # Steps that did not end with their job, with their processes.
  for p in $(steps_and_children); do kill -KILL "$p" 2>/dev/null; done
  pids=()
}
finish() {
  local rc=$?
  trap - EXIT INT TERM HUP
  stop_all
  [ "$keep" -eq 1 ] || rm -rf "$dir"
  exit "$rc"
}
trap finish EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
trap 'exit 129' HUP

fail() {
  echo "slurm-local: cannot start Slurm: $*" >&2
  echo "$*" >"$dir/failed"
  exit 3
}

for c in munged mungekey slurmctld slurmd sbatch squeue sinfo scontrol sacct python3; do
  command -v "$c" >/dev/null 2>&1 || fail "$c not found (install slurm-wlm and munge: scripts/setup-debian.sh)"
done

# Free TCP ports for the controller and the node daemon.
read -r ctld_port slurmd_port < <(python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*[x.getsockname()[1] for x in s])') || fail "cannot find free ports"

mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log" || fail "cannot create folders in $dir"
chmod 700 "$dir/munge"

# munge: its own key and socket, so that it neither needs nor disturbs a system munged.
mungekey --create --keyfile="$dir/munge/munge.key" --force >/dev/null 2>&1 ||
  fail "mungekey cannot write $dir/munge/munge.key"
chmod 600 "$dir/munge/munge.key"
socket="$dir/munge/munge.socket"
munged --foreground --force --socket="$socket" --key-file="$dir/munge/munge.key" \
  --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munge/munged.seed" \
  >>"$dir/log/munged.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do [ -S "$socket" ] && break; kill -0 "${pids[0]}" 2>/dev/null || break; sleep 0.1; done
[ -S "$socket" ] || fail "munged did not start ($(tail -n 1 "$dir/log/munged.log" 2>/dev/null))"

# The node as slurmd sees it: name, CPUs, sockets, cores, threads, memory.
node_line=$(slurmd -C 2>/dev/null | head -n 1)
case "$node_line" in NodeName=*) ;; *) fail "slurmd -C printed no node line" ;; esac
node=$(hostname -s)
node_line="NodeName=$node NodeAddr=127.0.0.1 ${node_line#NodeName=* }"

cat >"$dir/slurm.conf" <<EOF
# Written by scripts/slurm-local.sh: a one-node cluster in $dir.
ClusterName=kinexlocal
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool/%n
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups: processes are tracked by their parent links, tasks are not bound.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
SwitchType=switch/none
# No accounting database (slurmdbd needs MySQL): finished jobs go to a text file that sacct -c reads.
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/jobcomp.txt
# Cores are scheduled one by one, so that array tasks share the node; jobs start at once.
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
KillWait=5
MinJobAge=600
MaxArraySize=100001
SlurmctldTimeout=30
SlurmdTimeout=60
$node_line State=UNKNOWN
PartitionName=local Nodes=$node Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
export SLURM_CONF="$dir/slurm.conf"

slurmctld -D -i -f "$SLURM_CONF" >>"$dir/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" -N "$node" >>"$dir/log/slurmd.out" 2>&1 &
pids+=($!)

# Wait until the node is idle (at most 60 s).
state=""
for _ in $(seq 600); do
  for p in "${pids[@]}"; do
    kill -0 "$p" 2>/dev/null || fail "a daemon ended at start (see $dir/log: $(tail -n 1 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" 2>/dev/null | tr '\n' ' '))"
  done
  state=$(sinfo -h -N -n "$node" -o %T 2>/dev/null | head -n 1)
  [ "$state" = "idle" ] && break
  sleep 0.1
done
[ "$state" = "idle" ] || fail "the node is not idle after 60 s (state '${state:-none}'; logs in $dir/log)"

echo "export SLURM_CONF=$SLURM_CONF" >"$dir/ready"
echo "slurm-local: node $node idle ($(echo "$node_line" | grep -o 'CPUs=[0-9]*'), $(echo "$node_line" | grep -o 'RealMemory=[0-9]*') MB); export SLURM_CONF=$SLURM_CONF" >&2

if [ $# -gt 0 ]; then
  "$@"
  exit $?
fi
echo "slurm-local: stop with Ctrl-D or Ctrl-C" >&2
while read -r _; do :; done
exit 0
