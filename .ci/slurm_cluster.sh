#!/usr/bin/env bash
# A single-node SLURM cluster for the tests: munged, slurmctld and slurmd, all run as root from a
# state directory of their own (config, munge key and socket, spool, state, logs), so nothing under
# /etc or /var is read or changed.
#
#   .ci/slurm_cluster.sh start    bring it up (a no-op when it is already up); prints the SLURM_CONF line
#   .ci/slurm_cluster.sh stop     stop the daemons it started (by their pid files)
#   .ci/slurm_cluster.sh status   exit 0 when every daemon is alive and the node accepts jobs
#   .ci/slurm_cluster.sh env      print `export SLURM_CONF=...` for a shell: eval "$(.ci/slurm_cluster.sh env)"
#
# SLURM_TEST_DIR   the state directory (default ${TMPDIR:-/tmp}/dac-slurm-test)
# SLURM_TEST_PORT  slurmctld's port; slurmd takes the next one (default 16817)
#
# The node is this host with its CPUs and memory; one partition, `debug`. Accounting is off
# (accounting_storage/none): the launchers here read job states from squeue/scontrol (see
# paper_figures/README.md, "On a cluster").
set -euo pipefail

DIR="${SLURM_TEST_DIR:-${TMPDIR:-/tmp}/dac-slurm-test}"
PORT="${SLURM_TEST_PORT:-16817}"
CONF="$DIR/slurm.conf"
START_TIMEOUT_S=60

die() { echo "slurm_cluster: $*" >&2; exit 1; }

alive() { [[ -f "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

daemons_alive() {
  alive "$DIR/munged.pid" && alive "$DIR/slurmctld.pid" && alive "$DIR/slurmd.pid"
}

node_ready() {
  local state
  state="$(SLURM_CONF="$CONF" timeout 10 sinfo -h -o %T 2>/dev/null | head -n1)" || return 1
  [[ "$state" == idle* || "$state" == mixed* || "$state" == allocated* ]]
}

status() { daemons_alive && node_ready; }

write_config() {
  local host cpus memory_mb
  host="$(hostname -s)"
  cpus="$(nproc)"
  # Leave 1 GiB to the system; RealMemory above what slurmd finds would drain the node.
  memory_mb=$(( $(awk '/MemTotal/ {print int($2 / 1024)}' /proc/meminfo) - 1024 ))
  cat > "$CONF" <<EOF
ClusterName=dactest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
# cred_expire is also how long a requeued job waits before it may start again (default 120 s).
AuthInfo=socket=$DIR/munge/munge.socket,cred_expire=15
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
# No cgroups (containers rarely delegate them): processes tracked by parentage, no task binding.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerParameters=sched_interval=1,bf_interval=1
# Jobs stay visible to scontrol for 10 minutes after they end.
JobRequeue=1
MinJobAge=600
KillWait=10
ReturnToService=2
SlurmdParameters=config_overrides
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$memory_mb State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

start() {
  command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null \
    || die "slurmctld, slurmd or munged not found (apt-get install slurm-wlm munge)"
  [[ "$(id -u)" == 0 ]] || die "slurmd must run as root to start jobs as their user (this is uid $(id -u))"
  exec 9>"${DIR%/}.lock"
  flock 9  # two test processes starting it at once: the second finds it up (the daemons never hold fd 9)
  if status; then
    echo "slurm_cluster: already up ($DIR)"
    echo "export SLURM_CONF=$CONF"
    return 0
  fi
  stop >/dev/null 2>&1 || true
  rm -rf "$DIR"
  mkdir -p "$DIR"/{munge,state,spool,log}
  chmod 700 "$DIR" "$DIR/munge"
  write_config
  local began=$SECONDS
  mungekey --create --keyfile="$DIR/munge/munge.key" --force >/dev/null
  munged --force --key-file="$DIR/munge/munge.key" --socket="$DIR/munge/munge.socket" \
    --pid-file="$DIR/munged.pid" --log-file="$DIR/log/munged.log" --seed-file="$DIR/munge/seed" 9>&- \
    || die "munged did not start: $(tail -n 3 "$DIR/log/munged.log" 2>/dev/null)"
  slurmctld -f "$CONF" -c 9>&- || die "slurmctld did not start: $(tail -n 3 "$DIR/log/slurmctld.log" 2>/dev/null)"
  slurmd -f "$CONF" 9>&- || die "slurmd did not start: $(tail -n 3 "$DIR/log/slurmd.log" 2>/dev/null)"
  until status; do
    if (( SECONDS - began > START_TIMEOUT_S )); then
      die "the node is not idle after ${START_TIMEOUT_S}s; slurmctld: $(tail -n 2 "$DIR/log/slurmctld.log") slurmd: $(tail -n 2 "$DIR/log/slurmd.log")"
    fi
    sleep 0.5
  done
  echo "slurm_cluster: up in $((SECONDS - began))s ($DIR)"
  echo "export SLURM_CONF=$CONF"
}

stop_daemon() {
  local pidfile="$DIR/$1.pid" pid
  alive "$pidfile" || return 0
  pid="$(cat "$pidfile")"
  kill "$pid"
  for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.2; done
  kill -9 "$pid" 2>/dev/null || true
}

stop() {
  # Jobs first, so none is left running under a slurmd that is gone.
  if alive "$DIR/slurmctld.pid"; then
    SLURM_CONF="$CONF" timeout 10 scancel --full --user=root 2>/dev/null || true
  fi
  stop_daemon slurmd
  stop_daemon slurmctld
  stop_daemon munged
  echo "slurm_cluster: stopped ($DIR)"
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status)
    if status; then echo "slurm_cluster: up ($DIR)"; else echo "slurm_cluster: down ($DIR)"; exit 1; fi ;;
  env) echo "export SLURM_CONF=$CONF" ;;
  *) echo "usage: $0 start|stop|status|env" >&2; exit 2 ;;
esac
