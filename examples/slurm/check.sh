#!/bin/bash
# The Slurm example on a real scheduler: a one-node Slurm (Debian's munge,
# slurmctld and slurmd, installed where missing; started here without
# systemd, no accounting), then examples/slurm/sweep.sbatch submitted as a
# user submits it, unchanged but for the task count and CPUs per task:
#
#   1. an array 0-3 and its dependent merge job: REPORT.md, report --json
#      and the records equal a single-machine sweep's;
#   2. a running task cancelled and resubmitted alone (sbatch --array=0),
#      and a pending one (--array=3): no run twice, none missing;
#   3. one array submitted twice on one folder at once: nothing cut, no run twice;
#   4. an array with gaps (--array=0,1,3) on a fresh folder: refused.
#
# It stops the daemons it started (by PID) and removes its folders, also
# when a check fails. Run as root (CI does: bash .ci/run). Usage:
#   FLEET=target/release/fleet bash examples/slurm/check.sh
set -euo pipefail
REPO=$(cd "$(dirname "$0")/../.." && pwd)
FLEET=$(realpath "${FLEET:-$REPO/target/release/fleet}")
[ -x "$FLEET" ] || { echo "check.sh: no fleet binary at $FLEET (cargo build --release)" >&2; exit 2; }
BASE=$(mktemp -d /tmp/fleet-slurm.XXXXXX)
chmod 755 "$BASE"
export SLURM_CONF=$BASE/etc/slurm.conf
PIDS=()

stop() {
    local pid
    for pid in "${PIDS[@]}"; do
        kill "$pid" 2>/dev/null || true
    done
    for pid in "${PIDS[@]}"; do
        for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
        kill -9 "$pid" 2>/dev/null || true
    done
    rm -rf "$BASE"
}
trap stop EXIT
fail() { echo "check.sh: FAILED: $*" >&2; exit 1; }
# Wait up to $1 s for the command after it to succeed.
within() {
    local t=$1; shift
    for _ in $(seq 1 $((t * 4))); do "$@" && return 0; sleep 0.25; done
    return 1
}

# 1. Packages (Debian 12: Slurm 22.05).
missing=""
for p in slurmctld slurmd slurm-client munge; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing >/dev/null
fi

# 2. munge, as the munge user, with its socket where Slurm looks (/run/munge).
mkdir -p "$BASE/etc" "$BASE/log" "$BASE/spool" "$BASE/state" "$BASE/work"
install -d -o munge -g munge -m 0700 "$BASE/munge" /var/lib/munge /var/log/munge
install -d -o munge -g munge -m 0755 /run/munge
[ -s /etc/munge/munge.key ] || mungekey --create --keyfile=/etc/munge/munge.key
chown munge:munge /etc/munge/munge.key
chmod 400 /etc/munge/munge.key
# It forks into the background once its socket is made; its PID from its file.
runuser -u munge -- /usr/sbin/munged --pid-file="$BASE/munge/munged.pid" --log-file="$BASE/munge/munged.log" ||
    fail "munged did not start: $(tail -3 "$BASE/munge/munged.log")"
within 10 test -s "$BASE/munge/munged.pid" || fail "munged wrote no PID file"
PIDS+=("$(cat "$BASE/munge/munged.pid")")
within 20 sh -c 'munge -n | unmunge >/dev/null 2>&1' || fail "munged did not start"

# 3. One node of 2 CPUs on 127.0.0.1 (NoInAddrAny: the daemons listen on it
#    only); a second partition lets 4 tasks share a CPU, for check 3.
cat > "$SLURM_CONF" <<EOF
ClusterName=fleet-check
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
CommunicationParameters=NoInAddrAny
MpiDefault=none
MailProg=/bin/true
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
ReturnToService=2
MinJobAge=600
SlurmctldPidFile=$BASE/slurmctld.pid
SlurmdPidFile=$BASE/slurmd.pid
SlurmdSpoolDir=$BASE/spool
StateSaveLocation=$BASE/state
SlurmctldLogFile=$BASE/log/slurmctld.log
SlurmdLogFile=$BASE/log/slurmd.log
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 RealMemory=2000 State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
PartitionName=shared Nodes=localhost Default=NO MaxTime=INFINITE State=UP OverSubscribe=FORCE:4
EOF
/usr/sbin/slurmctld -D -i -f "$SLURM_CONF" >"$BASE/log/slurmctld.out" 2>&1 &
PIDS+=($!)
within 30 sh -c 'scontrol ping 2>/dev/null | grep -q UP' || fail "slurmctld did not start: $(tail -5 "$BASE/log/slurmctld.log")"
/usr/sbin/slurmd -D -N localhost -f "$SLURM_CONF" >"$BASE/log/slurmd.out" 2>&1 &
PIDS+=($!)
within 60 sh -c '[ "$(sinfo -h -N -p debug -o %T 2>/dev/null)" = idle ]' || fail "slurmd did not come up: $(tail -5 "$BASE/log/slurmd.log")"
echo "check.sh: one-node Slurm $(sinfo -V | cut -d' ' -f2) up"

# Wait (at most $1 s) until none of the jobs after it is queued or running.
wait_jobs() {
    local t=$1; shift
    within "$t" sh -c "! squeue -h -j $(IFS=,; echo "$*") 2>/dev/null | grep -q ." || fail "jobs $* still queued after $t s"
}
# A job's exit code (JOBID or JOBID_K), from slurmctld's memory of it.
exit_of() { scontrol show job "$1" 2>/dev/null | grep -o ' ExitCode=[0-9]*' | head -1 | cut -d= -f2; }
# The records of folder $1: lines, and distinct runs.
lines() { cat "$1"/runs*.jsonl | wc -l; }
distinct() { cat "$1"/runs*.jsonl | sort -u | wc -l; }

cd "$BASE/work"
export FLEET
SBATCH="$REPO/examples/slurm/sweep.sbatch"
"$FLEET" sweep --preset paper --out single -q >/dev/null
"$FLEET" report single >/dev/null
"$FLEET" report --json single > single.json
RUNS=$(wc -l < single/runs.jsonl)

# Check 1: the array and its merge job, as the example's header gives them.
J=$(sbatch --parsable --array=0-3 --cpus-per-task=1 "$SBATCH")
R=$(sbatch --parsable --dependency=afterok:$J -o merge-%j.log \
    --wrap "\"$FLEET\" report results/paper >/dev/null && \"$FLEET\" report --json results/paper > sharded.json")
wait_jobs 300 "$J" "$R"
[ "$(exit_of "$R")" = 0 ] || fail "the merge job failed: $(cat merge-*.log)"
ls fleet-paper-"${J}"_[0-3].log >/dev/null || fail "no %A_%a logs"
cmp results/paper/REPORT.md single/REPORT.md || fail "REPORT.md differs from a single-machine sweep's"
cmp sharded.json single.json || fail "report --json differs from a single-machine sweep's"
diff -r -q -x 'runs*.jsonl' -x shards.json results/paper single || fail "tables, figures or sweep.json differ"
cmp <(cat results/paper/runs-*.jsonl | sort) <(sort single/runs.jsonl) || fail "the records differ"
echo "check.sh: 1. array 0-3 + merge job: REPORT.md, report --json, tables, figures, sweep.json and records equal a single-machine sweep's"

# Check 2: task 0 cancelled while it runs, task 3 while it waits; each resubmitted alone.
J=$(sbatch --parsable --array=0-3 --cpus-per-task=1 --export=ALL,OUT=resubmitted "$SBATCH")
within 60 sh -c "[ -s resubmitted/runs-1-of-4.jsonl ]" || fail "task 0 wrote nothing"
scancel "${J}_0" "${J}_3"
wait_jobs 300 "$J"
for k in 0 3; do
    K=$(sbatch --parsable --array=$k --cpus-per-task=1 --export=ALL,OUT=resubmitted "$SBATCH")
    wait_jobs 300 "$K"
    [ "$(exit_of "$K")" = 0 ] || fail "task $k resubmitted failed: $(cat fleet-paper-"${K}"_$k.log)"
    grep -q "shard $((k + 1))/4" fleet-paper-"${K}"_$k.log || fail "task $k resubmitted ran another shard: $(cat fleet-paper-"${K}"_$k.log)"
done
[ "$(lines resubmitted)" = "$RUNS" ] && [ "$(distinct resubmitted)" = "$RUNS" ] ||
    fail "resubmitted: $(lines resubmitted) records, $(distinct resubmitted) distinct, of $RUNS runs"
"$FLEET" report resubmitted >/dev/null || fail "the report of the resubmitted folder is partial"
echo "check.sh: 2. tasks cancelled (running and pending) and resubmitted alone: $RUNS records of $RUNS runs, none twice"

# Check 3: one array submitted twice on one folder at once (4 tasks share a CPU).
A=$(sbatch --parsable --array=0-1 --cpus-per-task=1 -p shared --export=ALL,OUT=twice "$SBATCH")
B=$(sbatch --parsable --array=0-1 --cpus-per-task=1 -p shared --export=ALL,OUT=twice "$SBATCH")
wait_jobs 300 "$A" "$B"
for j in "${A}_0" "${A}_1" "${B}_0" "${B}_1"; do
    [ "$(exit_of "$j")" = 0 ] || fail "task $j of the array submitted twice failed: $(cat fleet-paper-"$j".log)"
done
[ "$(lines twice)" = "$RUNS" ] && [ "$(distinct twice)" = "$RUNS" ] ||
    fail "submitted twice: $(lines twice) records, $(distinct twice) distinct, of $RUNS runs"
"$FLEET" report twice >/dev/null || fail "the report of the folder submitted twice is partial"
echo "check.sh: 3. one array submitted twice at once: $RUNS records of $RUNS runs, none cut, none twice"

# Check 4: an array with gaps starts no folder.
G=$(sbatch --parsable --array=0,1,3 --cpus-per-task=1 --export=ALL,OUT=gaps "$SBATCH")
wait_jobs 120 "$G"
for k in 0 1 3; do
    [ "$(exit_of "${G}_$k")" != 0 ] || fail "task $k of an array with gaps ran"
    grep -q "a Slurm array with gaps" fleet-paper-"${G}"_$k.log || fail "task $k: $(cat fleet-paper-"${G}"_$k.log)"
done
! ls gaps/runs*.jsonl >/dev/null 2>&1 || fail "an array with gaps wrote records"
echo "check.sh: 4. an array with gaps (--array=0,1,3) refused by every task, nothing written"
echo "check.sh: all checks passed"
