#!/usr/bin/env bash
# A single-node SLURM cluster on this machine, for the workflow's SLURM test.
#
#   tests/slurm/cluster.sh up       install slurm-wlm, munge and libpmix-dev if missing,
#                                   start munged, slurmctld and slurmd, wait until the
#                                   node is idle and a one-task srun step runs
#   tests/slurm/cluster.sh status   print the daemons' state and `sinfo`
#   tests/slurm/cluster.sh env      print `export SLURM_CONF=...` for client commands:
#                                   eval "$(tests/slurm/cluster.sh env)"
#   tests/slurm/cluster.sh logs     print the tail of every daemon log
#   tests/slurm/cluster.sh down     cancel all jobs and stop the daemons
#   tests/slurm/cluster.sh purge    down, then delete the state directory
#
# Everything the cluster writes (config, munge key and socket, spool, logs, pid files)
# lives in GRANMIX_SLURM_DIR, default ${TMPDIR:-/tmp}/granmix-slurm; nothing is
# written to /etc, and the system's own munge key is not touched. Client commands
# (sbatch, srun, squeue, sinfo) find this cluster through SLURM_CONF, which `env`
# prints. Inside a job, the Snakemake job-step executor clears every SLURM_* variable
# before it runs a rule's shell command, SLURM_CONF included, so a rule's `srun` would
# find no cluster. Slurm's clients also look for /run/slurm/conf/slurm.conf, where a
# compute node running "configless" keeps the configuration it was sent; `up` links
# that path to this cluster's slurm.conf, as a configless node would, and `down`
# removes the link. A /etc/slurm/slurm.conf would take precedence over it, so `up`
# refuses to run when one exists (this machine then belongs to a real cluster).
#
# `up` is idempotent: daemons already running are left alone (slurmctld and slurmd
# are restarted only if the slurm.conf it writes has changed); run it as often as you
# like. It needs root (to install packages and because slurmd must start job steps
# as the submitting user). The node is described with the machine's real CPU layout
# and memory as reported by `slurmd -C`.
#
# The cluster has no accounting database (slurmdbd), so `sacct` only answers
# "Slurm accounting storage is disabled". `squeue` shows a finished job for MinJobAge
# (600) seconds, which is enough for the Snakemake SLURM executor to follow its jobs
# when told to use it (--slurm-status-command squeue). Open MPI programs are started with
# `srun --mpi=pmix` (Debian's Open MPI and Slurm share libpmix2); see
# workflow/profiles/slurm/config.yaml.
set -euo pipefail

STATE=${GRANMIX_SLURM_DIR:-${TMPDIR:-/tmp}/granmix-slurm}
CTLD_PORT=${GRANMIX_SLURM_CTLD_PORT:-6817}
SLURMD_PORT=${GRANMIX_SLURM_SLURMD_PORT:-6818}
UP_TIMEOUT=${GRANMIX_SLURM_TIMEOUT:-60}
# libpmix-dev: Slurm's mpi/pmix plugin dlopens .../pmix2/lib/libpmix.so, the
# unversioned name that only the -dev package ships; without it `srun --mpi=pmix`
# fails with "can not load PMIx library". It must be present when slurmd starts.
PACKAGES="slurm-wlm munge libpmix-dev"

CONF=$STATE/etc/slurm.conf
RUN_CONF_DIR=/run/slurm/conf
MUNGE_DIR=$STATE/munge
MUNGE_SOCKET=$MUNGE_DIR/munge.socket.2
MUNGE_PID=$MUNGE_DIR/munged.pid
CTLD_PID=$STATE/run/slurmctld.pid
SLURMD_PID=$STATE/run/slurmd.pid
LOG=$STATE/log

say() { echo "cluster: $*" >&2; }
die() { say "$*"; exit 1; }

running() { # running PIDFILE: is the process named in PIDFILE alive?
  [[ -s $1 ]] && kill -0 "$(cat "$1")" 2>/dev/null
}

install_packages() {
  local missing="" p
  for p in $PACKAGES; do
    dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"
  done
  if [[ -n $missing ]]; then
    [[ $(id -u) == 0 ]] || die "installing$missing needs root"
    say "installing Debian packages:$missing"
    apt-get update -qq
    # The packages would start their own services with the system's configuration;
    # this cluster runs its daemons by hand with its own. A policy-rc.d answering 101
    # ("action forbidden") stops invoke-rc.d from starting them, as in containers.
    local policy=/usr/sbin/policy-rc.d own_policy=0 rc=0
    if [[ ! -e $policy ]]; then
      printf '#!/bin/sh\nexit 101\n' >"$policy" && chmod 0755 "$policy" && own_policy=1
    fi
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing >/dev/null || rc=$?
    ((own_policy)) && rm -f "$policy"
    ((rc == 0)) || die "apt-get install$missing failed (exit $rc)"
  fi
  for p in munged slurmctld slurmd sinfo srun sbatch; do
    command -v "$p" >/dev/null || die "$p is missing after installing $PACKAGES"
  done
}

write_config() {
  local host node_line cpus mem
  host=$(hostname -s)
  # `slurmd -C` prints the node line Slurm would detect, e.g.
  # NodeName=vm CPUs=2 Boards=1 SocketsPerBoard=1 CoresPerSocket=2 ThreadsPerCore=1 RealMemory=24105
  node_line=$(slurmd -C | grep '^NodeName=') || die "slurmd -C printed no node line"
  node_line=${node_line#NodeName=* }
  cpus=$(sed -n 's/.*CPUs=\([0-9]*\).*/\1/p' <<<"$node_line")
  mem=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$node_line")
  [[ -n $cpus && -n $mem ]] || die "cannot read CPUs and RealMemory from: $node_line"
  mkdir -p "$STATE/etc"
  cat >"$CONF.new" <<EOF
# Written by tests/slurm/cluster.sh: a one-node cluster for testing.
ClusterName=granmix
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE_SOCKET
StateSaveLocation=$STATE/spool/slurmctld
SlurmdSpoolDir=$STATE/spool/slurmd
SlurmctldPidFile=$CTLD_PID
SlurmdPidFile=$SLURMD_PID
SlurmctldLogFile=$LOG/slurmctld.log
SlurmdLogFile=$LOG/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups: process tracking by parent pid works in containers and VMs alike.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
# MPI programs choose their plugin explicitly (srun --mpi=pmix), as on most clusters.
MpiDefault=none
SchedulerType=sched/backfill
# Cores and memory are both consumable, so --mem requests are checked and counted.
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU=$((mem / cpus))
# No accounting database (sacct does not work); squeue keeps finished jobs for
# MinJobAge seconds, long enough for a status poll to see how each job ended.
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MinJobAge=600
ReturnToService=2
SlurmdTimeout=60
InactiveLimit=0
KillWait=10
NodeName=$host NodeAddr=127.0.0.1 $node_line State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  if [[ -f $CONF ]] && cmp -s "$CONF" "$CONF.new"; then
    rm "$CONF.new"
  else
    mv "$CONF.new" "$CONF"
    CONFIG_CHANGED=1
  fi
}

start_munge() {
  if running "$MUNGE_PID"; then return; fi
  mkdir -p "$MUNGE_DIR"
  chmod 0700 "$MUNGE_DIR"
  if [[ ! -s $MUNGE_DIR/munge.key ]]; then
    mungekey --create --keyfile="$MUNGE_DIR/munge.key" --force
    chmod 0400 "$MUNGE_DIR/munge.key"
  fi
  # --force: munged refuses to run as root or with its files in a world-writable
  # tree such as /tmp unless told to; this is a throwaway test cluster.
  munged --force --key-file="$MUNGE_DIR/munge.key" --socket="$MUNGE_SOCKET" \
    --pid-file="$MUNGE_PID" --log-file="$LOG/munged.log" \
    --seed-file="$MUNGE_DIR/munged.seed" 2>>"$LOG/munged.log" \
    || { tail -20 "$LOG/munged.log" >&2; die "munged did not start"; }
  local i
  for ((i = 0; i < 50; i++)); do
    [[ -S $MUNGE_SOCKET ]] && running "$MUNGE_PID" && return
    sleep 0.1
  done
  tail -20 "$LOG/munged.log" >&2
  die "munged did not create its socket $MUNGE_SOCKET"
}

start_slurm() {
  mkdir -p "$STATE/spool/slurmctld" "$STATE/spool/slurmd" "$STATE/run"
  if ! running "$CTLD_PID"; then
    slurmctld -f "$CONF" 2>>"$LOG/slurmctld.log" \
      || { tail -20 "$LOG/slurmctld.log" >&2; die "slurmctld did not start"; }
  fi
  if ! running "$SLURMD_PID"; then
    slurmd -f "$CONF" 2>>"$LOG/slurmd.log" \
      || { tail -20 "$LOG/slurmd.log" >&2; die "slurmd did not start"; }
  fi
}

link_run_conf() {
  # See the header: how a rule's srun finds the cluster once SLURM_CONF is cleared.
  [[ -e /etc/slurm/slurm.conf ]] \
    && die "/etc/slurm/slurm.conf exists: this machine is configured for another cluster"
  if [[ -e $RUN_CONF_DIR/slurm.conf && ! -L $RUN_CONF_DIR/slurm.conf ]]; then
    die "$RUN_CONF_DIR/slurm.conf exists and is not this cluster's link"
  fi
  mkdir -p "$RUN_CONF_DIR"
  ln -sfn "$CONF" "$RUN_CONF_DIR/slurm.conf"
}

unlink_run_conf() {
  if [[ -L $RUN_CONF_DIR/slurm.conf && $(readlink "$RUN_CONF_DIR/slurm.conf") == "$CONF" ]]; then
    rm -f "$RUN_CONF_DIR/slurm.conf"
    rmdir "$RUN_CONF_DIR" /run/slurm 2>/dev/null || true
  fi
}

node_state() {
  SLURM_CONF=$CONF sinfo -h -N -o '%t' 2>/dev/null | head -1
}

wait_idle() {
  local t0 state
  t0=$SECONDS
  while ((SECONDS - t0 < UP_TIMEOUT)); do
    state=$(node_state || true)
    case $state in
      idle | mix | alloc)
        # The node may show idle from slurmctld's saved state before slurmd has
        # registered; a one-task step proves munge, slurmctld and slurmd all work.
        if SLURM_CONF=$CONF timeout 20 srun -N1 -n1 -t 1 true 2>>"$LOG/srun-check.log"; then
          return 0
        fi ;;
      drain* | down* | drng)
        # A node that was down when slurmctld last ran comes back on request.
        SLURM_CONF=$CONF scontrol update nodename="$(hostname -s)" state=resume 2>/dev/null || true ;;
    esac
    sleep 0.5
  done
  say "the node did not become idle within ${UP_TIMEOUT}s (state: ${state:-none})"
  logs >&2
  return 1
}

logs() {
  local f
  for f in "$LOG"/munged.log "$LOG"/slurmctld.log "$LOG"/slurmd.log; do
    [[ -f $f ]] || continue
    echo "==> $f <=="
    tail -n 40 "$f"
  done
}

up() {
  local t0=$SECONDS
  [[ $(id -u) == 0 ]] \
    || die "up needs root (slurmd starts jobs as their owner); run the SLURM tests as root or deselect them with -m 'not slurm'"
  install_packages
  mkdir -p "$LOG"
  CONFIG_CHANGED=0
  write_config
  if ((CONFIG_CHANGED)) && { running "$CTLD_PID" || running "$SLURMD_PID"; }; then
    say "slurm.conf changed; restarting slurmctld and slurmd"
    stop_pid slurmd "$SLURMD_PID"
    stop_pid slurmctld "$CTLD_PID"
  fi
  link_run_conf
  start_munge
  start_slurm
  wait_idle || exit 1
  say "up in $((SECONDS - t0))s; SLURM_CONF=$CONF"
}

stop_pid() { # stop_pid NAME PIDFILE
  local pid i
  running "$2" || return 0
  pid=$(cat "$2")
  kill "$pid" 2>/dev/null || true
  for ((i = 0; i < 100; i++)); do
    kill -0 "$pid" 2>/dev/null || { rm -f "$2"; return 0; }
    sleep 0.1
  done
  say "$1 (pid $pid) ignored SIGTERM for 10s; sending SIGKILL"
  kill -9 "$pid" 2>/dev/null || true
  rm -f "$2"
}

down() {
  if running "$CTLD_PID"; then
    SLURM_CONF=$CONF scancel --full --quiet --user="$(id -un)" 2>/dev/null || true
    local i
    for ((i = 0; i < 50; i++)); do
      [[ -z $(SLURM_CONF=$CONF squeue -h -t R,CG,PD -o %i 2>/dev/null) ]] && break
      sleep 0.2
    done
  fi
  stop_pid slurmd "$SLURMD_PID"
  stop_pid slurmctld "$CTLD_PID"
  stop_pid munged "$MUNGE_PID"
  unlink_run_conf
}

status() {
  local name pidfile rc=0
  for name in munged slurmctld slurmd; do
    case $name in
      munged) pidfile=$MUNGE_PID ;;
      slurmctld) pidfile=$CTLD_PID ;;
      slurmd) pidfile=$SLURMD_PID ;;
    esac
    if running "$pidfile"; then
      echo "$name: running (pid $(cat "$pidfile"))"
    else
      echo "$name: stopped"
      rc=1
    fi
  done
  echo "SLURM_CONF=$CONF"
  if ((rc == 0)); then SLURM_CONF=$CONF sinfo -N -l || rc=1; fi
  return $rc
}

case ${1:-} in
  up) up ;;
  down) down ;;
  purge) down; rm -rf "$STATE" ;;
  status) status ;;
  env) echo "export SLURM_CONF=$CONF" ;;
  logs) logs ;;
  *) echo "usage: $0 up|down|status|env|logs|purge" >&2; exit 2 ;;
esac
