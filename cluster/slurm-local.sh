#!/usr/bin/env bash
# A single-node SLURM cluster on this machine (Debian's slurm-wlm and munge), for running
# the workflow through the SLURM executor plugin (profiles/slurm-local) and for its tests.
#
#   cluster/slurm-local.sh start    # install if missing, configure, start, wait until idle
#   cluster/slurm-local.sh stop     # stop slurmctld, slurmd and the munged this script started
#   cluster/slurm-local.sh status   # daemons, sinfo; exit 0 only when the node takes jobs
#   cluster/slurm-local.sh conf     # print the slurm.conf that start writes
#
# Idempotent: start on a running cluster only checks it (and resumes a drained node), stop on
# a stopped one does nothing. Needs root (apt-get, /etc/slurm, /etc/munge). Cgroup-free, for
# containers without systemd: proctrack/linuxproc, task/none, no accounting daemon (jobs are
# followed with squeue, so MinJobAge keeps finished jobs visible for an hour). One node,
# `hostname -s` on 127.0.0.1, with this machine's CPUs (nproc) and memory (slurmd -C), in
# partition "local"; select/cons_tres with CR_CPU, so every CPU takes a 1-CPU job.
# Exit codes of start: 0 running, 3 SLURM could not be installed (apt-get failed), 1 any
# other failure (configuration, daemons, timeout) with the daemon logs' tails printed.
# Environment: SLURM_LOCAL_STATE (state, spool and logs; default /var/lib/slurm-local),
# SLURM_LOCAL_TIMEOUT (seconds to wait for the node; default 120).
set -euo pipefail

STATE=${SLURM_LOCAL_STATE:-/var/lib/slurm-local}
TIMEOUT=${SLURM_LOCAL_TIMEOUT:-120}
CONF_DIR=/etc/slurm
CONF=$CONF_DIR/slurm.conf
PARTITION=local
NODE=$(hostname -s)
PACKAGES=(slurmctld slurmd slurm-client munge)

log() { echo "slurm-local: $*" >&2; }

# the process of a pid file runs (a zombie, not yet reaped by init, counts as gone)
pid_alive() {
    [[ -s $1 ]] || return 1
    local pid state
    pid=$(cat "$1")
    state=$(awk '{print $3}' "/proc/$pid/stat" 2>/dev/null) || return 1
    [[ -n $state && $state != Z ]]
}

installed() {
    command -v slurmctld >/dev/null && command -v slurmd >/dev/null &&
        command -v sbatch >/dev/null && command -v munged >/dev/null
}

install() {
    installed && return 0
    [[ $(id -u) == 0 ]] || { log "not root: cannot install ${PACKAGES[*]}"; return 3; }
    log "installing ${PACKAGES[*]} (apt-get)"
    export DEBIAN_FRONTEND=noninteractive
    local apt=(apt-get -o DPkg::Lock::Timeout=300 -y -q)
    # no daemon starts from the packages' scripts (no systemd here; this script starts them)
    local policy=/usr/sbin/policy-rc.d own_policy=0
    if [[ ! -e $policy ]]; then
        printf '#!/bin/sh\nexit 101\n' >"$policy" && chmod +x "$policy" && own_policy=1
    fi
    local rc=0
    if ! apt-cache show "${PACKAGES[@]}" >/dev/null 2>&1; then
        "${apt[@]}" update >/dev/null || rc=$?
    fi
    if [[ $rc == 0 ]]; then
        "${apt[@]}" install --no-install-recommends "${PACKAGES[@]}" >/dev/null || rc=$?
    fi
    if [[ $rc != 0 ]]; then  # stale package lists: one retry after an update
        rc=0
        "${apt[@]}" update >/dev/null &&
            "${apt[@]}" install --no-install-recommends "${PACKAGES[@]}" >/dev/null || rc=$?
    fi
    [[ $own_policy == 1 ]] && rm -f "$policy"
    if [[ $rc != 0 ]] || ! installed; then
        log "apt-get could not install ${PACKAGES[*]}"
        return 3
    fi
}

# node memory in MiB as slurmd detects it (slurmd refuses a RealMemory above that)
real_memory() {
    local m
    m=$(slurmd -C 2>/dev/null | tr ' ' '\n' | sed -n 's/^RealMemory=//p' | head -1)
    [[ -n $m ]] || m=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024))
    echo "$m"
}

write_conf() {
    cat <<CONF
# written by cluster/slurm-local.sh: a single-node cluster on localhost, cgroup-free
ClusterName=turbnav-local
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
ReturnToService=2
MinJobAge=3600
KillWait=10
InactiveLimit=0
SlurmctldPort=6817
SlurmdPort=6818
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmdSpoolDir=$STATE/slurmd
StateSaveLocation=$STATE/ctld
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$(nproc) RealMemory=$(real_memory) State=UNKNOWN
PartitionName=$PARTITION Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
CONF
}

start_munge() {
    local pidfile=/run/munge/munged.pid
    if pid_alive $pidfile && munge -n </dev/null | unmunge >/dev/null 2>&1; then return 0; fi
    mkdir -p /run/munge /var/log/munge /var/lib/munge /etc/munge
    chown munge:munge /run/munge /var/log/munge /var/lib/munge /etc/munge
    chmod 0755 /run/munge
    if [[ ! -s /etc/munge/munge.key ]]; then
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    fi
    chown munge:munge /etc/munge/munge.key && chmod 0400 /etc/munge/munge.key
    runuser -u munge -- /usr/sbin/munged
    echo started >"$STATE/munged.ours"
    for _ in $(seq 50); do
        munge -n </dev/null | unmunge >/dev/null 2>&1 && return 0
        sleep 0.1
    done
    log "munged does not answer"; return 1
}

node_state() { sinfo -h -n "$NODE" -p "$PARTITION" -o %T 2>/dev/null | head -1; }

tails() {
    for f in "$STATE"/log/slurmctld.log "$STATE"/log/slurmd.log; do
        [[ -f $f ]] && { echo "--- $f"; tail -n 20 "$f"; }
    done >&2
}

start() {
    local t0=$SECONDS rc=0
    install || return $?
    mkdir -p "$STATE"/{slurmd,ctld,log} "$CONF_DIR"
    local new
    new=$(write_conf)
    if [[ ! -f $CONF ]] || [[ $new != "$(cat "$CONF")" ]]; then
        if pid_alive "$STATE/slurmctld.pid"; then  # a new configuration: restart on it
            scontrol shutdown >/dev/null 2>&1 || true
            wait_gone "$STATE/slurmctld.pid" "$STATE/slurmd.pid"
        fi
        printf '%s\n' "$new" >"$CONF"
    fi
    start_munge || { tails; return 1; }
    pid_alive "$STATE/slurmctld.pid" || slurmctld || rc=$?
    pid_alive "$STATE/slurmd.pid" || slurmd -N "$NODE" || rc=$?
    [[ $rc == 0 ]] || { log "a daemon did not start (exit $rc)"; tails; return 1; }
    local state=""
    while ((SECONDS - t0 < TIMEOUT)); do
        state=$(node_state)
        case $state in
            idle | mixed | allocated | completing) break ;;
            drained | draining | drain*)  # left drained by an earlier run: take jobs again
                scontrol update nodename="$NODE" state=resume >/dev/null 2>&1 || true ;;
        esac
        sleep 0.5
    done
    case $state in
        idle | mixed | allocated | completing)
            log "node $NODE $state in partition $PARTITION ($((SECONDS - t0)) s)" ;;
        *) log "node $NODE not up after ${TIMEOUT} s (state '${state}')"; tails; return 1 ;;
    esac
}

wait_gone() {
    for _ in $(seq 100); do
        local alive=0
        for p in "$@"; do pid_alive "$p" && alive=1; done
        [[ $alive == 0 ]] && return 0
        sleep 0.2
    done
    return 1
}

stop() {
    if pid_alive "$STATE/slurmctld.pid" || pid_alive "$STATE/slurmd.pid"; then
        scontrol shutdown >/dev/null 2>&1 || true
        if ! wait_gone "$STATE/slurmctld.pid" "$STATE/slurmd.pid"; then
            for p in "$STATE/slurmctld.pid" "$STATE/slurmd.pid"; do
                pid_alive "$p" && kill "$(cat "$p")" 2>/dev/null || true
            done
            wait_gone "$STATE/slurmctld.pid" "$STATE/slurmd.pid" || true
        fi
    fi
    if [[ -f $STATE/munged.ours ]] && pid_alive /run/munge/munged.pid; then
        kill "$(cat /run/munge/munged.pid)" 2>/dev/null || true
        wait_gone /run/munge/munged.pid || true
    fi
    rm -f "$STATE/munged.ours"
    log "stopped"
}

status() {
    local ok=0
    for d in slurmctld slurmd; do
        if pid_alive "$STATE/$d.pid"; then echo "$d: running (pid $(cat "$STATE/$d.pid"))"
        else echo "$d: not running"; ok=1; fi
    done
    if pid_alive /run/munge/munged.pid; then echo "munged: running"
    else echo "munged: not running"; ok=1; fi
    if [[ $ok == 0 ]]; then
        sinfo -N -o "%N %P %T %c %m" 2>/dev/null || ok=1
        case $(node_state) in idle | mixed | allocated | completing) ;; *) ok=1 ;; esac
    fi
    return $ok
}

case ${1:-} in
    start) start ;;
    stop) stop ;;
    status) status ;;
    conf) installed && write_conf ;;
    *) echo "usage: $0 start|stop|status|conf" >&2; exit 2 ;;
esac
