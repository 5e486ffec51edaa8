#!/usr/bin/env bash
# Bring up a real single-node SLURM cluster on this host (Debian 12, no systemd):
# munged, slurmctld and slurmd started by hand as daemons, all on `hostname -s`.
#
#   .ci/slurm-up.sh                 # install if missing, configure, start, wait
#   SLURM_UP_TIMEOUT=120 .ci/slurm-up.sh
#
# Idempotent: if the three daemons run and the node answers idle (or busy), it only
# reports.
# Ends with `slurm: node HOST idle (N CPUs)`; on timeout, fails with the daemons' logs.
set -euo pipefail

TIMEOUT=${SLURM_UP_TIMEOUT:-60}
HOST=$(hostname -s)
CONF=/etc/slurm/slurm.conf
LOG=/var/log/slurm
CTLD_PID=/run/slurmctld.pid
SLURMD_PID=/run/slurmd.pid
MUNGE_KEY=/etc/munge/munge.key

die() {
  echo "slurm-up.sh: FAIL: $*" >&2
  for f in /var/log/munge/munged.log "$LOG/slurmctld.log" "$LOG/slurmd.log"; do
    [[ -f $f ]] && { echo "--- tail $f" >&2; tail -n 40 "$f" >&2; }
  done
  exit 1
}
running() { [[ -s $1 ]] && kill -0 "$(cat "$1")" 2>/dev/null; }
munge_ok() { command -v munge >/dev/null && munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }
node_state() { sinfo -h -N -n "$HOST" -o %T 2>/dev/null | head -n1; }
slurmd_started() { scontrol show node "$HOST" 2>/dev/null | sed -n 's/.*SlurmdStartTime=\([^ ]*\).*/\1/p'; }
# Busy counts as up: rerunning while jobs run must not wait for them.
ready() { [[ $1 == idle || $1 == mixed || $1 == allocated || $1 == completing ]]; }
report() { echo "slurm: node $HOST $(node_state) ($(sinfo -h -N -n "$HOST" -o %c) CPUs)"; }

# Node declared with an explicit 1-thread-per-core topology and config_overrides,
# so CR_Core hands out single CPUs whatever the VM reports (e.g. 1 core x 2 threads)
# and a hardware mismatch never drains the node. linuxproc/none because cgroupfs is
# often read-only in CI containers (and a v1/v2 hybrid where it is writable). MinJobAge is long on purpose: `sbatch --wait`
# on an array only reads its tasks' exit codes at the end, so a task that failed
# early must still be in memory then (the price: its polls back off to 32 s).
CPUS=$(nproc)
MEM=$(awk '/^MemTotal:/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)
conf=$(cat <<EOF
# Written by .ci/slurm-up.sh: single-node CI cluster.
ClusterName=ci
SlurmctldHost=$HOST(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurm/ctld
SlurmdSpoolDir=/var/spool/slurm/d
SlurmctldPidFile=$CTLD_PID
SlurmdPidFile=$SLURMD_PID
SlurmctldLogFile=$LOG/slurmctld.log
SlurmdLogFile=$LOG/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
MinJobAge=3600
MaxJobCount=100000
MailProg=/bin/true
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmdParameters=config_overrides
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
ReturnToService=2
MaxArraySize=1001
KillWait=5
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS Sockets=1 CoresPerSocket=$CPUS ThreadsPerCore=1 RealMemory=$MEM State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
)
# Fast path; sinfo is only asked once the pid files say the daemons live, since
# it stalls retrying when slurmctld is down.
if [[ -f $CONF && $(<"$CONF") == "$conf" ]] && munge_ok && running "$CTLD_PID" && running "$SLURMD_PID" && ready "$(node_state)"; then
  report
  exit 0
fi

missing=()
for p in munge slurmctld slurmd slurm-client; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'ok installed' || missing+=("$p")
done
if ((${#missing[@]})); then
  export DEBIAN_FRONTEND=noninteractive
  # Package lists may be absent or stale on a fresh image: update only if needed.
  apt-get install -y --no-install-recommends "${missing[@]}" ||
    { apt-get update && apt-get install -y --no-install-recommends "${missing[@]}"; } ||
    die "apt-get install ${missing[*]}"
fi

# munge: the key and dirs must belong to the munge user or munged refuses to start;
# /run/munge is normally made by systemd-tmpfiles, so create it ourselves.
install -d -o munge -g munge -m 0700 /etc/munge /var/lib/munge /var/log/munge
install -d -o munge -g munge -m 0755 /run/munge
[[ -s $MUNGE_KEY ]] || mungekey --create --keyfile="$MUNGE_KEY"
chown munge:munge "$MUNGE_KEY" && chmod 0400 "$MUNGE_KEY"
if ! munge_ok; then
  runuser -u munge -- /usr/sbin/munged || die "munged did not start"
  for _ in $(seq 50); do munge_ok && break; sleep 0.1; done
  munge_ok || die "munged does not answer"
fi

install -d -m 0755 /etc/slurm "$LOG" /var/spool/slurm/ctld /var/spool/slurm/d
# A changed config (e.g. other CPU count) needs the slurm daemons restarted.
if [[ ! -f $CONF || $(<"$CONF") != "$conf" ]]; then
  printf '%s\n' "$conf" >"$CONF"
  for pf in "$SLURMD_PID" "$CTLD_PID"; do
    if running "$pf"; then
      pid=$(cat "$pf"); kill "$pid"
      for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    fi
  done
fi

running "$CTLD_PID" || slurmctld || die "slurmctld did not start"
# slurmctld recovers the node as idle from its saved state, so a fresh slurmd
# only counts once it has registered (its SlurmdStartTime is from this run).
since=
if ! running "$SLURMD_PID"; then
  since=$(date +%FT%T)
  slurmd || die "slurmd did not start"
fi

deadline=$((SECONDS + TIMEOUT))
while :; do
  state=$(node_state) || true
  t=$(slurmd_started) || true
  ready "$state" && [[ $t == [0-9]* && ! $t < ${since:-0} ]] && break
  # A node left down/drained by an earlier run (e.g. killed slurmd) is ours to resume.
  case $state in down* | drain*) scontrol update NodeName="$HOST" State=RESUME 2>/dev/null || true ;; esac
  ((SECONDS < deadline)) || die "node $HOST not ready after ${TIMEOUT}s (state: ${state:-no answer}, SlurmdStartTime: ${t:-none})"
  running "$CTLD_PID" || die "slurmctld exited"
  running "$SLURMD_PID" || die "slurmd exited"
  sleep 1
done
[[ $(sinfo -h -p debug -o %a) == up ]] || die "partition debug is not up"
report
