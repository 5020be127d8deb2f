#!/usr/bin/env bash
# Sharded campaign on a real scheduler, checked against a single run (issue 14, deliverable 9).
#
# On one Debian machine, as root:
#   1. installs Slurm and munge from Debian's packages (apt-get install slurm-wlm munge) when
#      they are missing;
#   2. starts munged and a single-node Slurm (slurmctld and slurmd as daemons, from a
#      slurm.conf written into the work folder: /etc/slurm is not touched) and waits until
#      `sinfo` shows the node idle;
#   3. builds the boresight binary (cargo build --release -p boresight);
#   4. submits the job array of docs/campaigns.md ("Slurm job array"), one task per shard,
#      waits for it (squeue) and checks that every task completed (jobcomp.log);
#   5. merges the shards with `boresight merge`;
#   6. runs the same campaign in a single run;
#   7. compares every deterministic output of the merged and the single run byte for byte
#      (cmp); timing.json is the one output that differs by design (docs/campaigns.md).
# It exits non-zero on any difference, and stops the daemons it started on the way out.
#
# Usage: scripts/slurm-campaign.sh            (from anywhere; the checkout is found from here)
# Settings, from the environment:
#   SCENARIO  scenario file or preset        (default crates/sim/presets/beyond.ron)
#   FRAMES    frames of the campaign          (default 20000)
#   SHARDS    array tasks, one shard each     (default 4)
#   WORK      a fresh folder for everything   (default target/slurm-campaign/<UTC time>)
#   KEEP_SLURM=1  leave munged, slurmctld and slurmd running at the end
#   SLURM_ONLY=1  stop once the node is idle (a check of steps 1 and 2)
#   BORESIGHT_BIN a boresight binary to use instead of building one (step 3 skipped)
#
# Works without systemd or cgroups (a container): the process tracking is
# proctrack/linuxproc, there is no task plugin (task/none), no accounting
# (jobacct_gather/none, accounting_storage/none); finished jobs are recorded by
# jobcomp/filetxt in $WORK/slurm/jobcomp.log.

set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
scenario=${SCENARIO:-crates/sim/presets/beyond.ron}
frames=${FRAMES:-20000}
shards=${SHARDS:-4}
work=${WORK:-$repo/target/slurm-campaign/$(date -u +%Y%m%dT%H%M%SZ)}

say() { printf '[slurm-campaign %s] %s\n' "$(date -u +%H:%M:%S)" "$*"; }
die() { say "error: $*" >&2; exit 1; }
# Seconds, to 0.1 s, between two `date +%s%N` readings.
seconds() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", (b - a) / 1e9 }'; }

[[ $(id -u) -eq 0 ]] || die "run as root: it installs packages and starts the Slurm daemons"
[[ $shards =~ ^[1-9][0-9]*$ ]] || die "SHARDS must be a positive integer, found '$shards'"
[[ $frames =~ ^[1-9][0-9]*$ ]] || die "FRAMES must be a positive integer, found '$frames'"
# A relative scenario path is the checkout's (the presets live there).
if [[ $scenario == *.ron && $scenario != /* ]]; then scenario=$repo/$scenario; fi
# Fresh folders: `boresight campaign` and `merge` may refuse a non-empty --out.
[[ ! -e $work ]] || die "$work exists; give a fresh WORK"
mkdir -p "$work"/{slurm/state,slurm/spool,logs,shards,merged,single}
work=$(cd "$work" && pwd)
# The campaign's folder name is the scenario's `name`, which for the presets is the file stem.
name=$(basename "$scenario" .ron)

# ---------------------------------------------------------------- 1. packages
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    say "installing slurm-wlm and munge from Debian's packages"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq slurm-wlm munge >/dev/null
fi
slurm_version=$(/usr/sbin/slurmd -V)
say "using $slurm_version (package slurm-wlm $(dpkg-query -W -f='${Version}' slurm-wlm)), $(munged --version 2>&1 | head -n1)"

# ---------------------------------------------------------------- 2. munge and Slurm
started=()   # pid files of the daemons this script started
cleanup() {
    local rc=$?
    if [[ ${KEEP_SLURM:-0} != 1 ]]; then
        # Stop only what we started, newest first, by the pid each daemon wrote.
        for ((i = ${#started[@]} - 1; i >= 0; i--)); do
            local pidfile=${started[i]}
            if [[ -s $pidfile ]]; then kill "$(cat "$pidfile")" 2>/dev/null || true; fi
        done
    fi
    exit "$rc"
}
trap cleanup EXIT

# munge: Debian's package creates /etc/munge/munge.key; make one if it is missing.
if [[ ! -s /etc/munge/munge.key ]]; then
    say "creating the munge key"
    mungekey --create --keyfile=/etc/munge/munge.key
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
fi
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    say "starting munged"
    # The package made /etc/munge, /var/lib/munge and /var/log/munge; /run is empty at boot.
    install -d -o munge -g munge -m 0755 /run/munge
    # munged daemonises and writes its pid file itself; it runs as the munge user.
    runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/munged.pid
    started+=(/run/munge/munged.pid)
    for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
    munge -n | unmunge >/dev/null || die "munged does not answer"
fi

# A minimal slurm.conf for this one machine, in the work folder. Client commands find it
# through SLURM_CONF, the daemons through -f.
host=$(hostname -s)
cpus=$(nproc)
export SLURM_CONF=$work/slurm/slurm.conf
cat >"$SLURM_CONF" <<EOF
# Single-node Slurm written by scripts/slurm-campaign.sh.
ClusterName=boresight
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
MpiDefault=none
# No systemd or cgroup hierarchy to delegate in a container: track processes by their
# parents, no task plugin, no accounting.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$work/slurm/jobcomp.log
SchedulerType=sched/backfill
# One CPU is the unit of allocation: two one-CPU tasks share a two-CPU node.
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
StateSaveLocation=$work/slurm/state
SlurmdSpoolDir=$work/slurm/spool
SlurmctldPidFile=$work/slurm/slurmctld.pid
SlurmdPidFile=$work/slurm/slurmd.pid
SlurmctldLogFile=$work/slurm/slurmctld.log
SlurmdLogFile=$work/slurm/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
# Keep finished jobs visible to scontrol for an hour (there is no accounting database).
MinJobAge=3600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
if pgrep -x slurmctld >/dev/null || pgrep -x slurmd >/dev/null; then
    die "a slurmctld or slurmd is already running; stop it first (this script starts its own)"
fi
say "starting slurmctld and slurmd ($cpus CPUs on node $host)"
/usr/sbin/slurmctld -f "$SLURM_CONF" -i
started+=("$work/slurm/slurmctld.pid")
/usr/sbin/slurmd -f "$SLURM_CONF"
started+=("$work/slurm/slurmd.pid")
state=
for _ in $(seq 120); do
    state=$(sinfo -h -N -n "$host" -o %t 2>/dev/null || true)
    [[ $state == idle ]] && break
    sleep 1
done
[[ $state == idle ]] || die "node $host is '$state', not idle, after 120 s (see $work/slurm/*.log)"
sinfo
if [[ ${SLURM_ONLY:-0} == 1 ]]; then say "SLURM_ONLY=1: the scheduler works; stopping here"; exit 0; fi

# ---------------------------------------------------------------- 3. the binary
if [[ -n ${BORESIGHT_BIN:-} ]]; then
    # A binary built or installed already (on a cluster: the one every node can run).
    bin=$(realpath "$BORESIGHT_BIN")
    say "using $bin (BORESIGHT_BIN; not rebuilt)"
else
    say "building boresight (cargo build --release -p boresight)"
    (cd "$repo" && cargo build --release -p boresight)
    bin=$repo/target/release/boresight
fi
"$bin" --version

# ---------------------------------------------------------------- 4. the job array
# The batch script of docs/campaigns.md, with the binary, scenario and sizes filled in.
cat >"$work/campaign.sbatch" <<EOF
#!/bin/bash
#SBATCH --job-name=boresight-$name
#SBATCH --array=0-$((shards - 1))
#SBATCH --cpus-per-task=1
#SBATCH --output=$work/logs/%A_%a.out
set -euo pipefail
"$bin" campaign "$scenario" --frames $frames \\
    --shard \${SLURM_ARRAY_TASK_ID}/$shards --out "$work/shards/\${SLURM_ARRAY_TASK_ID}" \\
    --threads \${SLURM_CPUS_PER_TASK}
EOF
say "submitting $shards array tasks ($frames frames of $name)"
t0=$(date +%s%N)
job=$(sbatch --parsable --chdir="$work" "$work/campaign.sbatch")
job=${job%%;*}
say "array job $job submitted"
# Wait by polling squeue every second (sbatch --wait would do, but it polls at doubling
# intervals, up to 32 s, which would be most of the wall time measured here).
while [[ -n $(squeue -h -j "$job" -o %i 2>/dev/null) ]]; do sleep 1; done
t1=$(date +%s%N)
array_s=$(seconds "$t0" "$t1")
scontrol show job "$job" >"$work/logs/scontrol-job.txt" 2>&1 || true
# Every task must have completed with exit code 0 (jobcomp.log has one line per task).
sleep 1
done_ok=$(grep "ArrayJobId=$job " "$work/slurm/jobcomp.log" \
    | grep "JobState=COMPLETED" | grep -c "ExitCode=0:0" || true)
failed=$(grep "ArrayJobId=$job " "$work/slurm/jobcomp.log" | grep -vc "JobState=COMPLETED" || true)
[[ $done_ok -eq $shards && $failed -eq 0 ]] \
    || die "array job $job: $done_ok of $shards tasks completed (see $work/logs, $work/slurm/jobcomp.log)"
# The tasks' own span: first start to last end, from jobcomp.log (1 s resolution).
span=$(grep "ArrayJobId=$job " "$work/slurm/jobcomp.log" \
    | sed -E 's/.*StartTime=([^ ]+) EndTime=([^ ]+).*/\1 \2/' \
    | while read -r a b; do echo "$(date -d "$a" +%s) $(date -d "$b" +%s)"; done \
    | awk 'NR == 1 || $1 < s { s = $1 } NR == 1 || $2 > e { e = $2 } END { print e - s }')
say "array job $job: $shards tasks completed; $array_s s from submission to the last task's end, tasks' span $span s"

# ---------------------------------------------------------------- 5. merge
t0=$(date +%s%N)
"$bin" merge "$work"/shards/*/"$name" --out "$work/merged/$name"
t1=$(date +%s%N)
merge_s=$(seconds "$t0" "$t1")

# ---------------------------------------------------------------- 6. single run
t0=$(date +%s%N)
"$bin" campaign "$scenario" --frames "$frames" --out "$work/single" \
    --threads "$cpus" >"$work/logs/single.out" 2>&1 \
    || { cat "$work/logs/single.out" >&2; die "the single run failed"; }
t1=$(date +%s%N)
single_s=$(seconds "$t0" "$t1")

# ---------------------------------------------------------------- 7. compare
merged=$work/merged/$name
single=$work/single/$name
differ=0
compared=0
# Every file either run wrote, except timing.json (not deterministic by design) and the
# spill files of a store (temporary, unnamed: none remain).
mapfile -t files < <(
    { (cd "$merged" && find . -type f) ; (cd "$single" && find . -type f) ; } \
        | grep -v '^\./timing\.json$' | sort -u
)
for f in "${files[@]}"; do
    if [[ ! -f $merged/$f ]]; then
        say "only in the single run: $f"; differ=1
    elif [[ ! -f $single/$f ]]; then
        say "only in the merged run: $f"; differ=1
    elif ! cmp "$merged/$f" "$single/$f"; then
        differ=1
    fi
    compared=$((compared + 1))
done
[[ $compared -gt 0 ]] || die "no outputs to compare"

cat <<EOF | tee "$work/result.txt"
slurm:        $slurm_version, 1 node, $cpus CPUs
campaign:     $name, $frames frames, $shards shards ($scenario)
array job:    $array_s s from submission to the last task's end (job $job; tasks' span $span s)
merge:        $merge_s s
single run:   $single_s s ($cpus threads)
compared:     $compared files byte for byte (timing.json excluded)
result:       $([[ $differ -eq 0 ]] && echo "identical" || echo "DIFFERENT")
work folder:  $work
EOF
[[ $differ -eq 0 ]] || die "the merged and the single run differ"
