#!/bin/bash
# Peak memory of a command and every process it starts (the ranks of `train --processes N`), sampled every 0.5 s
# from /proc: the largest sum over the processes of their private memory (RssAnon), the largest shared-memory
# file set (the motion library in /dev/shm, counted once however many ranks map it), and each process's peak
# resident size (VmHWM, which counts a mapped shared page in every process that maps it).
#   scripts/peak_memory.sh COMMAND [ARGS...]
set -uo pipefail
[ $# -ge 1 ] || { echo "usage: $0 COMMAND [ARGS...]" >&2; exit 2; }
"$@" &
main=$!
peak_private=0 peak_shm=0
declare -A hwm
descendants() { local p=$1; echo "$p"; for c in $(cat /proc/"$p"/task/*/children 2>/dev/null); do descendants "$c"; done; }
while kill -0 "$main" 2>/dev/null; do
  private=0
  for p in $(descendants "$main"); do
    [ -r /proc/"$p"/status ] || continue
    a=$(awk '/^RssAnon:/ {print $2}' /proc/"$p"/status 2>/dev/null)
    h=$(awk '/^VmHWM:/ {print $2}' /proc/"$p"/status 2>/dev/null)
    private=$((private + ${a:-0}))
    [ -n "$h" ] && [ "${hwm[$p]:-0}" -lt "$h" ] && hwm[$p]=$h
  done
  shm=$(du -sk /dev/shm 2>/dev/null | awk '{print $1}')
  [ "$private" -gt "$peak_private" ] && peak_private=$private
  [ "${shm:-0}" -gt "$peak_shm" ] && peak_shm=$shm
  sleep 0.5
done
wait "$main"
rc=$?
{
  echo "peak memory of: $*"
  gb() { awk -v k="$1" 'BEGIN {printf "%.2f", k / 1048576}'; }
  echo "private memory, all processes together (peak of the sum): $(gb "$peak_private") GB"
  echo "/dev/shm (the shared motion library; peak): $(gb "$peak_shm") GB"
  echo "machine total (private + shared): $(gb $((peak_private + peak_shm))) GB"
  for p in "${!hwm[@]}"; do echo "  pid $p: peak resident $(gb "${hwm[$p]}") GB"; done
} >&2
exit $rc
