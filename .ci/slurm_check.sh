#!/usr/bin/env bash
# Cluster-submission check: a real one-node SLURM on loopback.
#
#   1. installs Debian's slurm-wlm and munge if needed (root + apt), starts munged, slurmctld and
#      slurmd with .ci/slurm/slurm.conf.in written to /etc/slurm/slurm.conf (node line from
#      `slurmd -C`, name from `hostname -s`, state/spool/run/log folders in a temporary folder);
#   2. runs the quick config in two clean copies of the workflow tree (Snakefile, workflow/,
#      config*.yaml, profiles/): locally with `snakemake --cores 2 --configfile config.yaml
#      config.quick.yaml`, and through SLURM with `timeout -k 10 <s> snakemake --profile
#      <repo>/profiles/slurm --configfile config.yaml config.quick.yaml`;
#   3. compares every file under results/ byte for byte (sorted sha256 lists).
#
# Prints "SKIPPED: <reason>" and exits 0 when no SLURM can be started here (not root, no apt or no
# network for the install, a SLURM not started by this script already running, daemons that do not
# come up). Exits 1 when SLURM is up but a run fails, times out, or any result differs or is missing.
# On exit the daemons it started (munged too) are stopped by the PIDs in their pid files, leftover
# jobs are cancelled, and /etc/slurm/slurm.conf is removed again (a previous one is restored): a
# slurm.conf without a running controller would make every later `snakemake` start slower, because
# the SLURM plugin asks `scontrol show config` (10 s timeout) whenever Snakemake builds its CLI.
# Both runs import one snapshot of src/ (on PYTHONPATH, inherited by the sbatch jobs through
# --export=ALL), so edits to the working tree while the check runs cannot make them differ.
# Facts and traps: docs/cluster.md#traps.
#
# Environment knobs:
#   RDABS_SLURM_TIMEOUT   seconds allowed for the SLURM run (default 900)
#   RDABS_SLURM_ARGS      extra snakemake arguments for both runs (default "--config variants=[paper]";
#                         set it empty to run both variants of the quick config)
#   RDABS_SLURM_SRC       package source to snapshot instead of <repo>/src (for experiments)
#   RDABS_SLURM_KEEP=1    keep the temporary folder (logs, both result trees) even on success
set -uo pipefail

REPO="$(cd "$(dirname "$0")/.." && pwd)"
TEMPLATE="$REPO/.ci/slurm/slurm.conf.in"
CONF=/etc/slurm/slurm.conf
MARKER="# written by rdabs .ci/slurm_check.sh"
MUNGE_MARK=/run/munge/rdabs-slurm-check.started
LOCK=/run/lock/rdabs-slurm-check.lock
RUN_TIMEOUT="${RDABS_SLURM_TIMEOUT:-900}"
# default: the quick config restricted to the paper variant (30 SLURM jobs; ~2 min). RDABS_SLURM_ARGS="" runs both.
read -r -a EXTRA <<<"${RDABS_SLURM_ARGS---config variants=[paper]}"
CONFIGS=(config.yaml config.quick.yaml)
export OPENBLAS_NUM_THREADS=1 PYTHONUNBUFFERED=1
unset SLURM_CONF

say() { echo "[slurm_check] $*"; }
skip() { echo "SKIPPED: $*"; exit 0; }
die() { echo "FAILED: $*"; exit 1; }
now() { date +%s.%N; }
secs() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.1f", b - a}'; }

# ---------------------------------------------------------------- preconditions (skip, not fail)
[ "$(id -u)" = 0 ] || skip "not root (uid $(id -u)); a SLURM cluster cannot be set up here"
[ -r "$TEMPLATE" ] || die "missing $TEMPLATE"
command -v snakemake >/dev/null || die "snakemake is not on PATH (run the README install command first)"
command -v flock >/dev/null || skip "no flock (util-linux)"
mkdir -p "$(dirname "$LOCK")"
exec 9>"$LOCK"
flock -w 300 9 || skip "another slurm_check.sh holds $LOCK"
# Every process started below gets fd 9 closed (`9>&-`): a daemon that inherits it would hold the
# lock after this script ends.

live_pid() {  # live_pid <pidfile> <comm>: the pid, if that process is alive and is <comm>
  local pid
  [ -n "$1" ] && [ -r "$1" ] || return 1
  pid="$(tr -dc 0-9 <"$1")"
  [ -n "$pid" ] && [ -r "/proc/$pid/comm" ] && [ "$(cat "/proc/$pid/comm")" = "$2" ] && echo "$pid"
}

stop_pidfile() {  # stop_pidfile <pidfile> <comm>: SIGTERM, wait up to 10 s, then SIGKILL
  local pid
  pid="$(live_pid "$1" "$2")" || return 0
  kill -TERM "$pid" 2>/dev/null
  for _ in $(seq 50); do [ -d "/proc/$pid" ] || break; sleep 0.2; done
  if [ -d "/proc/$pid" ]; then say "$2 ($pid) ignored SIGTERM, sending SIGKILL"; kill -KILL "$pid" 2>/dev/null; fi
  say "stopped $2 (pid $pid)"
}

conf_value() { sed -n "s/^$1=//p" "$2" | head -1; }

# Daemons left behind by an earlier run of this script that was killed: stop them by their pid files.
if [ -f "$CONF" ] && grep -qxF "$MARKER" "$CONF"; then
  say "stopping the cluster left by an earlier, interrupted run"
  squeue -h -o %i 2>/dev/null | xargs -r scancel 2>/dev/null
  for _ in $(seq 25); do [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.2; done
  stop_pidfile "$(conf_value SlurmdPidFile "$CONF")" slurmd
  stop_pidfile "$(conf_value SlurmctldPidFile "$CONF")" slurmctld
  rm -f "$CONF"
fi
if pgrep -x slurmctld >/dev/null || pgrep -x slurmd >/dev/null; then
  skip "a SLURM daemon not started by this script is running (slurmctld: $(pgrep -d, -x slurmctld), slurmd: $(pgrep -d, -x slurmd)); not touching it"
fi

t_setup0="$(now)"
need_install=0
for c in /usr/sbin/slurmctld /usr/sbin/slurmd /usr/sbin/munged /usr/bin/munge /usr/bin/sbatch /usr/bin/squeue /usr/bin/sinfo /usr/bin/scancel; do
  [ -x "$c" ] || need_install=1
done
if [ "$need_install" = 1 ]; then
  command -v apt-get >/dev/null || skip "slurm-wlm is not installed and there is no apt-get"
  say "installing slurm-wlm and munge"
  if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge; } >/tmp/rdabs-slurm-apt.log 2>&1; then
    tail -5 /tmp/rdabs-slurm-apt.log
    skip "apt-get could not install slurm-wlm and munge (log: /tmp/rdabs-slurm-apt.log)"
  fi
fi
t_install="$(now)"

# ---------------------------------------------------------------- from here on: cleanup on exit
DIR="$(mktemp -d /tmp/rdabs-slurm.XXXXXX)"
started_munged=0
conf_backup=""
wrote_conf=0
cluster_up=0

cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  if [ "$cluster_up" = 1 ]; then  # our private cluster: cancel what is left, then stop it
    squeue -h -o %i 2>/dev/null | xargs -r scancel 2>/dev/null
    for _ in $(seq 25); do [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.2; done
  fi
  stop_pidfile "$DIR/run/slurmd.pid" slurmd
  stop_pidfile "$DIR/run/slurmctld.pid" slurmctld
  if [ "$started_munged" = 1 ]; then stop_pidfile /run/munge/munged.pid munged; rm -f "$MUNGE_MARK"; fi
  if [ "$wrote_conf" = 1 ]; then
    rm -f "$CONF"
    if [ -n "$conf_backup" ]; then mv -f "$conf_backup" "$CONF"; fi
  fi
  if [ "$rc" = 0 ] && [ "${RDABS_SLURM_KEEP:-0}" != 1 ]; then
    rm -rf "$DIR"
  else
    say "kept $DIR (daemon logs in log/, runs in local/ and cluster/, their output in *.log)"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

show_logs() {
  local f
  for f in "$DIR/log/slurmctld.log" "$DIR/log/slurmd.log"; do
    if [ -f "$f" ]; then echo "---- tail $f"; tail -20 "$f"; fi
  done
}

# ---------------------------------------------------------------- munge
if munged_pid="$(live_pid /run/munge/munged.pid munged)"; then
  if [ -f "$MUNGE_MARK" ]; then
    started_munged=1  # started by an earlier, interrupted run of this script: ours to stop
    say "reusing munged (pid $munged_pid) left by an earlier run"
  else
    say "using the running munged (pid $munged_pid)"
  fi
else
  install -d -o munge -g munge -m 0755 /run/munge
  install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge
  if [ ! -s /etc/munge/munge.key ]; then
    install -d -o munge -g munge -m 0700 /etc/munge
    /usr/sbin/mungekey --create --keyfile=/etc/munge/munge.key || skip "could not create /etc/munge/munge.key"
    chown munge:munge /etc/munge/munge.key && chmod 0600 /etc/munge/munge.key
  fi
  runuser -u munge -- /usr/sbin/munged 9>&- || { tail -5 /var/log/munge/munged.log 2>/dev/null; skip "munged does not start"; }
  started_munged=1
  touch "$MUNGE_MARK"
fi
for _ in $(seq 50); do [ -S /run/munge/munge.socket.2 ] && break; sleep 0.1; done
munge -n </dev/null | unmunge >/dev/null 2>&1 || skip "munge does not work (munge -n | unmunge failed)"

# ---------------------------------------------------------------- slurm.conf and the daemons
host="$(hostname -s)"
hw="$(/usr/sbin/slurmd -C 2>/dev/null | head -1)"
[ -n "$hw" ] || skip "slurmd -C prints nothing"
node_mem="$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$hw")"
hw="$(sed -e 's/NodeName=[^ ]*//' -e 's/RealMemory=[^ ]*//' -e 's/  */ /g' -e 's/^ //' -e 's/ $//' <<<"$hw")"
avail_mb=$(( $(sed -n 's/^MemAvailable: *\([0-9]*\) kB/\1/p' /proc/meminfo) / 1024 ))
mem_mb=$(( avail_mb * 8 / 10 ))  # RealMemory below the free memory, or slurmd drains the node
if [ -n "$node_mem" ] && [ "$mem_mb" -gt "$node_mem" ]; then mem_mb="$node_mem"; fi
mkdir -p "$DIR"/{state,spool,run,log}

mkdir -p /etc/slurm
if [ -e "$CONF" ]; then
  conf_backup="$CONF.rdabs-backup.$$"
  mv "$CONF" "$conf_backup"
  say "moved the existing $CONF to $conf_backup (restored on exit)"
fi
wrote_conf=1
sed -e "s|@HOST@|$host|g" -e "s|@DIR@|$DIR|g" -e "s|@NODE_HW@|$hw|g" -e "s|@MEM_MB@|$mem_mb|g" "$TEMPLATE" >"$CONF"
say "node $host: $hw RealMemory=$mem_mb; state in $DIR"

/usr/sbin/slurmctld 9>&- || { show_logs; skip "slurmctld does not start"; }
cluster_up=1
/usr/sbin/slurmd 9>&- || { show_logs; skip "slurmd does not start"; }
state=""
for _ in $(seq 150); do
  state="$(sinfo -h -N -o %T 2>/dev/null | head -1)"
  [ "$state" = idle ] && break
  sleep 0.2
done
[ "$state" = idle ] || { show_logs; skip "the SLURM node is not idle after 30 s (state '${state:-none}')"; }
t_setup1="$(now)"
say "SLURM is up (node $host idle): setup $(secs "$t_setup0" "$t_setup1") s, of which install $(secs "$t_setup0" "$t_install") s"
# From here on SLURM is running: every problem is a failure, not a skip.

# ---------------------------------------------------------------- the two runs
mkdir -p "$DIR/src" && cp -a "${RDABS_SLURM_SRC:-$REPO/src}/." "$DIR/src/" || die "could not snapshot ${RDABS_SLURM_SRC:-$REPO/src}"
find "$DIR/src" -name __pycache__ -prune -exec rm -rf {} + 2>/dev/null
export PYTHONPATH="$DIR/src${PYTHONPATH:+:$PYTHONPATH}"
python -c "import rdabs, sys; sys.exit(0 if rdabs.__file__.startswith('$DIR/src/') else 1)" \
  || die "the src snapshot does not shadow the installed rdabs"

copy_workflow() {  # a clean copy of the workflow tree: no results/, logs/, benchmarks/, .snakemake/
  mkdir -p "$1"
  (cd "$REPO" && cp -a Snakefile workflow config.yaml config.quick.yaml profiles "$1/") || die "copy to $1 failed"
  find "$1" -name __pycache__ -prune -exec rm -rf {} + 2>/dev/null
}
LOCAL="$DIR/local"
CLUSTER="$DIR/cluster"
copy_workflow "$LOCAL"
copy_workflow "$CLUSTER"

say "local run: cd $LOCAL && snakemake --cores 2 ${EXTRA[*]} --configfile ${CONFIGS[*]}"
t0="$(now)"
(cd "$LOCAL" && snakemake --cores 2 "${EXTRA[@]}" --configfile "${CONFIGS[@]}") >"$DIR/local.log" 2>&1 9>&-
rc_local=$?
t1="$(now)"
if [ "$rc_local" != 0 ]; then tail -40 "$DIR/local.log"; die "the local run failed (exit $rc_local)"; fi
say "local run done in $(secs "$t0" "$t1") s ($(grep -o '[0-9]* of [0-9]* steps' "$DIR/local.log" | tail -1))"

say "SLURM run: cd $CLUSTER && timeout -k 10 $RUN_TIMEOUT snakemake --profile $REPO/profiles/slurm ${EXTRA[*]} --configfile ${CONFIGS[*]}"
t2="$(now)"
(cd "$CLUSTER" && timeout -k 10 "$RUN_TIMEOUT" snakemake --profile "$REPO/profiles/slurm" "${EXTRA[@]}" --configfile "${CONFIGS[@]}") >"$DIR/cluster.log" 2>&1 9>&-
rc_cluster=$?
t3="$(now)"
if [ "$rc_cluster" != 0 ]; then
  tail -60 "$DIR/cluster.log"; show_logs
  if [ "$rc_cluster" = 124 ] || [ "$rc_cluster" = 137 ]; then die "the SLURM run timed out after $RUN_TIMEOUT s"; fi
  die "the SLURM run failed (exit $rc_cluster)"
fi
n_sub="$(grep -c 'has been submitted with SLURM jobid' "$DIR/cluster.log")"
say "SLURM run done in $(secs "$t2" "$t3") s ($(grep -o '[0-9]* of [0-9]* steps' "$DIR/cluster.log" | tail -1), $n_sub SLURM jobs)"
[ "$n_sub" -gt 0 ] || { tail -40 "$DIR/cluster.log"; die "the SLURM run submitted no job to SLURM"; }

# ---------------------------------------------------------------- byte-for-byte comparison
# files by sha256, then the aliases (relative symlinks to the owner variant's file) by target
sha_list() {
  (cd "$1" && find results -type f -print0 2>/dev/null | LC_ALL=C sort -z | xargs -0 -r sha256sum)
  (cd "$1" && find results -type l -printf '%p -> %l\n' 2>/dev/null | LC_ALL=C sort)
}
sha_list "$LOCAL" >"$DIR/local.sha256"
sha_list "$CLUSTER" >"$DIR/cluster.sha256"
n_files="$(wc -l <"$DIR/local.sha256")"
n_h5="$(grep -c '\.h5$' "$DIR/local.sha256")"
[ "$n_files" -gt 0 ] || die "the local run wrote no file under results/"
if ! diff -u "$DIR/local.sha256" "$DIR/cluster.sha256" >"$DIR/sha256.diff"; then
  cat "$DIR/sha256.diff"
  n_bad="$(grep -c '^-[0-9a-f]' "$DIR/sha256.diff")"
  die "$n_bad of $n_files result files differ or are missing between the local (-) and the SLURM (+) run"
fi
say "results identical: $n_files files ($n_h5 .h5) byte for byte"
echo "== SLURM check passed: setup $(secs "$t_setup0" "$t_setup1") s, local run $(secs "$t0" "$t1") s, SLURM run $(secs "$t2" "$t3") s ($n_sub SLURM jobs, $n_files result files identical)"
