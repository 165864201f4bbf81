#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for `cargo xtask cluster-check` (see docs/cluster.md).
#
#   scripts/slurm-single-node.sh start    install slurm-wlm and munge if needed, write a minimal
#                                          slurm.conf for this host, start munged, slurmctld, slurmd
#   scripts/slurm-single-node.sh status   what runs, and the node as Slurm sees it
#   scripts/slurm-single-node.sh stop     stop the three daemons this script started
#
# Needs root (it installs packages, writes /etc/slurm/slurm.conf and starts daemons). Written for
# Debian (bookworm: Slurm 22.05) without systemd, e.g. in a container: the daemons are started
# directly and stopped by the process ids in their pid files, nothing else is touched.
#
# Everything the daemons write (state, spool, logs, pid files) goes under $FWPI_SLURM_DIR
# (default /tmp/fwpi-slurm). Process tracking is proctrack/linuxproc and task/none because
# cgroups are often read-only in containers; that is enough for one trusted user on one node.
set -euo pipefail

DIR=${FWPI_SLURM_DIR:-/tmp/fwpi-slurm}
CONF=/etc/slurm/slurm.conf
MARKER="# Written by fwpi scripts/slurm-single-node.sh"

die() {
    echo "slurm-single-node: $*" >&2
    exit 1
}

need_root() {
    [[ $(id -u) -eq 0 ]] || die "run as root (it installs packages and starts daemons)"
}

install_packages() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null &&
        command -v sbatch >/dev/null && command -v munged >/dev/null; then
        return
    fi
    echo "installing slurm-wlm and munge"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq slurm-wlm munge >/dev/null
}

# The node line must match what slurmd finds, or slurmd registers the node as invalid. CPUs and
# memory come from `slurmd -C`; sockets, cores and threads are left out on purpose so that every
# logical CPU is one schedulable unit (SelectTypeParameters=CR_CPU below).
node_line() {
    local host=$1 cpus mem
    cpus=$(nproc)
    mem=$(slurmd -C 2>/dev/null | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' | head -n1)
    # Leave some headroom: a job asking for all the memory slurmd reports must still fit.
    mem=$(((${mem:-1024}) * 9 / 10))
    echo "NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN"
}

write_conf() {
    local host=$1
    if [[ -e $CONF ]] && ! grep -qF "$MARKER" "$CONF"; then
        die "$CONF exists and was not written by this script: not overwriting it"
    fi
    mkdir -p /etc/slurm "$DIR"/{ctld,d,log}
    cat >"$CONF" <<EOF
$MARKER for a one-node test cluster; rewritten on every start.
ClusterName=fwpi-local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
# A merge job whose array failed is cancelled rather than left pending for ever.
SchedulerParameters=kill_invalid_depend
# Keep finished jobs visible to scontrol long enough for a caller to read their state.
MinJobAge=3600
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
StateSaveLocation=$DIR/ctld
SlurmdSpoolDir=$DIR/d
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldTimeout=30
SlurmdTimeout=60
$(node_line "$host")
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

pid_alive() {
    [[ -s $1 ]] && kill -0 "$(cat "$1")" 2>/dev/null
}

start_munge() {
    if pid_alive /run/munge/munged.pid; then
        return
    fi
    # The Debian package creates the key at install; create one if it is missing.
    if [[ ! -s /etc/munge/munge.key ]]; then
        mungekey --create --keyfile=/etc/munge/munge.key
    fi
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    chown munge:munge /run/munge /var/log/munge /var/lib/munge
    # munged refuses a key owned by another user than the one it runs as: run it as munge.
    runuser -u munge -- /usr/sbin/munged
    munge -n | unmunge >/dev/null || die "munge does not work (see /var/log/munge/munged.log)"
}

wait_for_node() {
    local i state
    for i in $(seq 1 60); do
        state=$(sinfo -h -N -o '%t' 2>/dev/null | head -n1 || true)
        case $state in
        idle* | mix* | alloc*)
            echo "node ready ($state)"
            return
            ;;
        esac
        sleep 1
    done
    die "the node did not become idle (state: ${state:-unknown}); see $DIR/log/"
}

start() {
    need_root
    install_packages
    local host
    host=$(hostname -s)
    if pid_alive "$DIR/slurmctld.pid" || pid_alive "$DIR/slurmd.pid"; then
        echo "already running (stop first to rewrite the configuration)"
        status
        return
    fi
    write_conf "$host"
    start_munge
    slurmctld
    # slurmd registers with the controller: give it a moment to listen.
    sleep 1
    slurmd
    wait_for_node
    # A node that was down in a previous state save comes back only when told to.
    scontrol update nodename="$host" state=resume 2>/dev/null || true
    status
}

stop_pidfile() {
    local name=$1 file=$2 pid i
    if ! pid_alive "$file"; then
        return
    fi
    pid=$(cat "$file")
    kill "$pid"
    for i in $(seq 1 20); do
        kill -0 "$pid" 2>/dev/null || {
            echo "stopped $name ($pid)"
            return
        }
        sleep 0.5
    done
    die "$name ($pid) did not stop"
}

stop() {
    need_root
    stop_pidfile slurmd "$DIR/slurmd.pid"
    stop_pidfile slurmctld "$DIR/slurmctld.pid"
    stop_pidfile munged /run/munge/munged.pid
}

status() {
    local name file
    for name in slurmctld slurmd munged; do
        file=$DIR/$name.pid
        [[ $name == munged ]] && file=/run/munge/munged.pid
        if pid_alive "$file"; then
            echo "$name: running ($(cat "$file"))"
        else
            echo "$name: not running"
        fi
    done
    if pid_alive "$DIR/slurmctld.pid"; then
        sinfo -N -o '%N %P %t %c %m' || true
    fi
}

case ${1:-} in
start) start ;;
stop) stop ;;
status) status ;;
*)
    echo "usage: $0 start|stop|status" >&2
    exit 2
    ;;
esac
