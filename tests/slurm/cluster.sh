#!/usr/bin/env bash
# One-node SLURM test cluster for bonus-her (Debian slurm 22.05 + munge, no systemd).
#
#   bash tests/slurm/cluster.sh start    # install if needed, configure, start, wait for idle node
#   bash tests/slurm/cluster.sh status   # exit 0 if all daemons run and the node answers
#   bash tests/slurm/cluster.sh stop     # cancel jobs, stop daemons by pid file, wait for exit
#
# Environment:
#   SLURM_TEST_DIR      state/spool/log/pid dir            (default /tmp/bonus-her-slurm)
#   SLURM_TEST_TIMEOUT  seconds to wait for an idle node   (default 60)
#   SLURM_TEST_PARTITION  partition name                   (default main)
#   SLURM_TEST_GPU_PARTITION  a second partition on the same node, for the profile's
#                       GPU route (no GPU behind it)       (default gpu)
#
# The generated config is $SLURM_TEST_DIR/slurm.conf. It is linked to
# /etc/slurm/slurm.conf when that path is free (or already our link), so that
# sbatch/squeue/scontrol (and Snakemake's SLURM plugin) find it without any
# environment variable, and `stop` removes the link again. Otherwise export
# SLURM_CONF=$SLURM_TEST_DIR/slurm.conf.
# Needs root (installs packages, runs slurmd).
set -euo pipefail

TEST_DIR="${SLURM_TEST_DIR:-/tmp/bonus-her-slurm}"
TIMEOUT="${SLURM_TEST_TIMEOUT:-60}"
PARTITION="${SLURM_TEST_PARTITION:-main}"
GPU_PARTITION="${SLURM_TEST_GPU_PARTITION:-gpu}"
CONF="$TEST_DIR/slurm.conf"
SYS_CONF=/etc/slurm/slurm.conf
RUN_DIR="$TEST_DIR/run"
LOG_DIR="$TEST_DIR/log"
MUNGE_PID="$RUN_DIR/munged.pid"
CTLD_PID="$RUN_DIR/slurmctld.pid"
SLURMD_PID="$RUN_DIR/slurmd.pid"
MUNGE_LOG="$LOG_DIR/munged.log"
CTLD_LOG="$LOG_DIR/slurmctld.log"
SLURMD_LOG="$LOG_DIR/slurmd.log"
HOST="$(hostname -s)"
export SLURM_CONF="$CONF"
export PATH="$PATH:/usr/sbin:/sbin"

log() { printf 'cluster.sh: %s\n' "$*" >&2; }
die() { log "ERROR: $*"; exit 1; }

# pid_alive PIDFILE NAME -> 0 if the pid in PIDFILE is alive and its comm is NAME
pid_alive() {
    local pidfile="$1" name="$2" pid comm
    [[ -s "$pidfile" ]] || return 1
    pid="$(tr -dc '0-9' <"$pidfile")"
    [[ -n "$pid" ]] || return 1
    [[ -r "/proc/$pid/comm" ]] || return 1
    comm="$(cat "/proc/$pid/comm" 2>/dev/null || true)"
    [[ "$comm" == "$name" ]]
}

read_pid() { tr -dc '0-9' <"$1"; }

show_logs() {
    local f
    for f in "$MUNGE_LOG" /var/log/munge/munged.log "$CTLD_LOG" "$SLURMD_LOG"; do
        if [[ -f "$f" ]]; then
            printf '\n===== tail -n 30 %s =====\n' "$f" >&2
            tail -n 30 "$f" >&2 || true
        else
            printf '\n===== %s: missing =====\n' "$f" >&2
        fi
    done
    printf '\n===== sinfo =====\n' >&2
    timeout 10 sinfo -N -l >&2 2>&1 || true
}

have_binaries() {
    command -v slurmctld >/dev/null 2>&1 &&
        command -v slurmd >/dev/null 2>&1 &&
        command -v sinfo >/dev/null 2>&1 &&
        command -v sbatch >/dev/null 2>&1 &&
        command -v munged >/dev/null 2>&1
}

install_packages() {
    if have_binaries; then
        return 0
    fi
    [[ "$(id -u)" -eq 0 ]] || die "slurm/munge are not installed and we are not root"
    log "installing slurmctld slurmd slurm-client munge (Debian packages)"
    export DEBIAN_FRONTEND=noninteractive
    # Keep package scripts from starting daemons (no systemd here; we start them).
    local policy=/usr/sbin/policy-rc.d made_policy=0
    if [[ ! -e "$policy" ]]; then
        printf '#!/bin/sh\nexit 101\n' >"$policy"
        chmod 0755 "$policy"
        made_policy=1
    fi
    local pkgs=(slurmctld slurmd slurm-client munge)
    local opts=(-y -q --no-install-recommends -o Dpkg::Options::=--force-confdef -o Dpkg::Options::=--force-confold)
    local rc=0
    if ! apt-get install "${opts[@]}" "${pkgs[@]}"; then
        log "install failed; running apt-get update and retrying"
        apt-get update -q && apt-get install "${opts[@]}" "${pkgs[@]}" || rc=$?
    fi
    if [[ "$made_policy" -eq 1 ]]; then
        rm -f "$policy"
    fi
    [[ "$rc" -eq 0 ]] || die "apt-get install ${pkgs[*]} failed (rc=$rc)"
    have_binaries || die "packages installed but slurm/munge binaries not found"
}

setup_munge() {
    id munge >/dev/null 2>&1 || die "user 'munge' does not exist (munge package broken?)"
    install -d -o munge -g munge -m 0700 /etc/munge /var/lib/munge /var/log/munge
    install -d -o munge -g munge -m 0755 /run/munge
    if [[ ! -s /etc/munge/munge.key ]]; then
        log "creating /etc/munge/munge.key"
        if command -v mungekey >/dev/null 2>&1; then
            mungekey --create --keyfile=/etc/munge/munge.key --force
        else
            dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
        fi
    fi
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
}

munge_works() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }

start_munge() {
    if pid_alive "$MUNGE_PID" munged && munge_works; then
        log "munged already running (pid $(read_pid "$MUNGE_PID"))"
        return 0
    fi
    if munge_works; then
        # Someone else's munged (e.g. system service): use it, do not manage it.
        log "using an already running munged (not started by this script)"
        rm -f "$MUNGE_PID"
        return 0
    fi
    rm -f /run/munge/munged.pid
    runuser -u munge -- "$(command -v munged)" --force >>"$MUNGE_LOG" 2>&1 ||
        { show_logs; die "munged failed to start"; }
    local i
    for ((i = 0; i < 50; i++)); do
        if [[ -s /run/munge/munged.pid ]] && munge_works; then
            cp /run/munge/munged.pid "$MUNGE_PID"
            log "munged started (pid $(read_pid "$MUNGE_PID"))"
            return 0
        fi
        sleep 0.1
    done
    show_logs
    die "munged did not come up (munge -n | unmunge fails)"
}

# is_our_link PATH -> 0 if PATH is a symlink to a (possibly deleted) conf of this script
is_our_link() {
    local target
    [[ -L "$1" ]] || return 1
    target="$(readlink "$1")"
    [[ ! -e "$target" ]] && return 0
    head -n 1 "$target" 2>/dev/null | grep -q 'Generated by tests/slurm/cluster.sh'
}

write_conf() {
    local cpus mem_total real_mem
    cpus="$(nproc)"
    mem_total="$(free -m | awk '/^Mem:/ {print $2}')"
    # a bit under the total: 90 %, at least 256 MiB below
    real_mem=$((mem_total * 9 / 10))
    if ((mem_total - real_mem < 256)); then
        real_mem=$((mem_total - 256))
    fi
    ((real_mem > 0)) || real_mem=1
    mkdir -p "$TEST_DIR/state" "$TEST_DIR/spool" "$RUN_DIR" "$LOG_DIR"
    cat >"$CONF" <<EOF
# Generated by tests/slurm/cluster.sh -- one-node test cluster, do not edit.
ClusterName=bonusher
SlurmctldHost=${HOST}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=${TEST_DIR}/state
SlurmdSpoolDir=${TEST_DIR}/spool
SlurmctldPidFile=${CTLD_PID}
SlurmdPidFile=${SLURMD_PID}
SlurmctldLogFile=${CTLD_LOG}
SlurmdLogFile=${SLURMD_LOG}
SlurmctldDebug=info
SlurmdDebug=info
# no cgroups, no accounting daemon
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
# keep finished jobs visible to squeue for 5 min (the Snakemake plugin polls squeue)
MinJobAge=300
ReturnToService=2
SlurmdParameters=config_overrides
SlurmctldTimeout=30
SlurmdTimeout=60
InactiveLimit=0
KillWait=5
Waittime=0
MailProg=/bin/true
NodeName=${HOST} NodeAddr=127.0.0.1 CPUs=${cpus} RealMemory=${real_mem} State=UNKNOWN
PartitionName=${PARTITION} Nodes=ALL Default=YES MaxTime=INFINITE State=UP
PartitionName=${GPU_PARTITION} Nodes=ALL Default=NO MaxTime=INFINITE State=UP
EOF
    # Make the config the system default when that is safe.
    mkdir -p /etc/slurm
    if [[ -L "$SYS_CONF" && "$(readlink "$SYS_CONF")" == "$CONF" ]]; then
        :
    elif [[ ! -e "$SYS_CONF" && ! -L "$SYS_CONF" ]] || is_our_link "$SYS_CONF"; then
        ln -sfn "$CONF" "$SYS_CONF"
        log "linked $SYS_CONF -> $CONF"
    else
        log "WARNING: $SYS_CONF exists and is not ours; clients need: export SLURM_CONF=$CONF"
    fi
}

node_state() { timeout 5 sinfo -h -N -n "$HOST" -o '%T' 2>/dev/null | head -n 1 || true; }

wait_idle() {
    local deadline=$((SECONDS + TIMEOUT)) state=""
    while ((SECONDS < deadline)); do
        pid_alive "$CTLD_PID" slurmctld || { show_logs; die "slurmctld exited"; }
        pid_alive "$SLURMD_PID" slurmd || { show_logs; die "slurmd exited"; }
        state="$(node_state)"
        case "$state" in
        idle | mixed | allocated | completing)
            return 0
            ;;
        *) ;;
        esac
        sleep 0.5
    done
    show_logs
    die "node $HOST not idle after ${TIMEOUT}s (state: '${state:-no answer}')"
}

start_daemon() {
    # start_daemon NAME PIDFILE LOGFILE ARGS... ; the daemons fork themselves
    local name="$1" pidfile="$2" logfile="$3" i
    shift 3
    if pid_alive "$pidfile" "$name"; then
        log "$name already running (pid $(read_pid "$pidfile"))"
        return 0
    fi
    rm -f "$pidfile"
    "$(command -v "$name")" "$@" </dev/null >>"$logfile" 2>&1 ||
        { show_logs; die "$name failed to start"; }
    for ((i = 0; i < 100; i++)); do
        if pid_alive "$pidfile" "$name"; then
            # a daemon that cannot bind its port dies right after forking
            sleep 0.3
            pid_alive "$pidfile" "$name" || break
            log "$name started (pid $(read_pid "$pidfile"))"
            return 0
        fi
        sleep 0.1
    done
    show_logs
    die "$name did not write a live pid file ($pidfile)"
}

cmd_start() {
    local t0=$SECONDS
    install_packages
    mkdir -p "$TEST_DIR" "$RUN_DIR" "$LOG_DIR"
    if pid_alive "$CTLD_PID" slurmctld && pid_alive "$SLURMD_PID" slurmd && munge_works; then
        wait_idle
        log "already running; node $HOST is $(node_state)"
        return 0
    fi
    setup_munge
    start_munge
    if ! pid_alive "$CTLD_PID" slurmctld && ! pid_alive "$SLURMD_PID" slurmd; then
        write_conf
    fi
    # -c: start from a clean job state (throwaway test cluster)
    start_daemon slurmctld "$CTLD_PID" "$CTLD_LOG" -c -f "$CONF"
    start_daemon slurmd "$SLURMD_PID" "$SLURMD_LOG" -f "$CONF"
    wait_idle
    log "up in $((SECONDS - t0))s: node $HOST $(node_state), partitions $PARTITION and $GPU_PARTITION, conf $CONF"
}

# stop_pidfile PIDFILE NAME
stop_pidfile() {
    local pidfile="$1" name="$2" pid i
    if ! pid_alive "$pidfile" "$name"; then
        rm -f "$pidfile"
        return 0
    fi
    pid="$(read_pid "$pidfile")"
    kill -TERM "$pid" 2>/dev/null || true
    for ((i = 0; i < 150; i++)); do
        [[ -d "/proc/$pid" ]] || break
        sleep 0.1
    done
    if [[ -d "/proc/$pid" ]]; then
        log "$name (pid $pid) ignored SIGTERM for 15s; sending SIGKILL"
        kill -KILL "$pid" 2>/dev/null || true
        for ((i = 0; i < 50; i++)); do
            [[ -d "/proc/$pid" ]] || break
            sleep 0.1
        done
    fi
    [[ ! -d "/proc/$pid" ]] || die "$name (pid $pid) does not exit"
    rm -f "$pidfile"
    log "$name (pid $pid) stopped"
}

cmd_stop() {
    local i jobs
    if pid_alive "$CTLD_PID" slurmctld; then
        jobs="$(timeout 10 squeue -h -o '%i' -t PD,R,CG,S 2>/dev/null || true)"
        if [[ -n "$jobs" ]]; then
            log "cancelling jobs: $(echo "$jobs" | tr '\n' ' ')"
            # shellcheck disable=SC2086 # word splitting of job ids intended
            timeout 10 scancel $jobs 2>/dev/null || true
            for ((i = 0; i < 40; i++)); do
                [[ -z "$(timeout 10 squeue -h -o '%i' -t PD,R,CG,S 2>/dev/null || true)" ]] && break
                sleep 0.5
            done
        fi
    fi
    stop_pidfile "$SLURMD_PID" slurmd
    stop_pidfile "$CTLD_PID" slurmctld
    stop_pidfile "$MUNGE_PID" munged
    # Left behind, the link sends every SLURM client to a controller that is gone: Snakemake's
    # SLURM plugin runs `scontrol show config` when it is imported, and each snakemake call
    # then waits 9 s for it (1.2 s without the link).
    if is_our_link "$SYS_CONF"; then
        rm -f "$SYS_CONF"
        log "unlinked $SYS_CONF"
    fi
    log "stopped"
}

cmd_status() {
    local rc=0 name pidfile
    for name in munged slurmctld slurmd; do
        case "$name" in
        munged) pidfile="$MUNGE_PID" ;;
        slurmctld) pidfile="$CTLD_PID" ;;
        slurmd) pidfile="$SLURMD_PID" ;;
        esac
        if pid_alive "$pidfile" "$name"; then
            printf '%-10s running (pid %s)\n' "$name" "$(read_pid "$pidfile")"
        elif [[ "$name" == munged ]] && munge_works; then
            printf '%-10s running (not managed by this script)\n' "$name"
        else
            printf '%-10s stopped\n' "$name"
            rc=3
        fi
    done
    if [[ "$rc" -eq 0 ]]; then
        printf 'node %s: %s\n' "$HOST" "$(node_state)"
        timeout 10 sinfo || rc=3
    fi
    printf 'SLURM_CONF=%s\n' "$CONF"
    return "$rc"
}

case "${1:-}" in
start) cmd_start ;;
stop) cmd_stop ;;
status) cmd_status ;;
*)
    echo "usage: $0 start|stop|status" >&2
    exit 2
    ;;
esac
