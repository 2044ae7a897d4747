#!/usr/bin/env bash
# Soak run of kinex batch (on demand): N generated assemblies, a tenth of them malformed, through
# `kinex batch --jobs J`. Checks that every good assembly's model matches its truth (kinex compare), that
# every bad one is a `failed` row with its reason, that no zombie or stray process is left, and samples
# the batch's memory over the run (it must stay flat). Prints a table for bench/README.md.
#
#   bench/soak.sh [--kinex build/cli/kinex] [--count 300] [--jobs 2] [--workdir DIR]
set -euo pipefail

kinex="$(dirname "$0")/../build/cli/kinex"
count=300
jobs=2
work="${TMPDIR:-/tmp}/kx_soak"
while [ $# -gt 0 ]; do
  case "$1" in
    --kinex) kinex="$2"; shift 2 ;;
    --count) count="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --workdir) work="$2"; shift 2 ;;
    *) echo "soak: unknown option $1" >&2; exit 2 ;;
  esac
done
kinex="$(realpath "$kinex")"
export POCL_CACHE_DIR="${POCL_CACHE_DIR:-$(dirname "$kinex")/../pocl-cache}"
rm -rf "$work"
mkdir -p "$work/in"

# Inputs: the generator's kinds in turn, each with its own seed; every tenth one malformed in one of five
# ways (an empty file, a truncated binary STL, a NaN coordinate, an absurd coordinate, garbage text).
kinds=(revolute cylindrical dshaft channel captured clearance servo stop rest press)
bad=0
for ((i = 0; i < count; i++)); do
  name=$(printf "a%03d" "$i")
  kind=${kinds[$((i % ${#kinds[@]}))]}
  "$kinex" synth "$kind" -o "$work/in/$name" --seed $((i + 1)) 2>/dev/null
  if [ $((i % 10)) -eq 9 ]; then
    bad=$((bad + 1))
    f=$(ls "$work/in/$name"/*.stl | head -1)
    case $(((i / 10) % 5)) in
      0) : > "$f" ;;
      1) truncate -s 300 "$f" ;;
      2) printf 'solid x\nfacet normal 0 0 1\nouter loop\nvertex nan 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n' > "$f" ;;
      3) printf 'solid x\nfacet normal 0 0 1\nouter loop\nvertex 1e31 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n' > "$f" ;;
      4) head -c 2000 /dev/urandom | base64 > "$f" ;;
    esac
    rm -f "$work/in/$name/truth.json"
  fi
done

# The batch, with its memory sampled every half second.
start=$(date +%s.%N)
"$kinex" batch --each "$work/in" --out "$work/out" --jobs "$jobs" --quiet &
pid=$!
: > "$work/rss"
zombies_max=0
while kill -0 "$pid" 2>/dev/null; do
  rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  [ -n "$rss" ] && echo "$(date +%s.%N) $rss" >> "$work/rss"
  z=$(ps -o stat= --ppid "$pid" 2>/dev/null | grep -c '^Z' || true)
  [ "$z" -gt "$zombies_max" ] && zombies_max=$z
  sleep 0.5
done
set +e
wait "$pid"
code=$?
set -e
secs=$(echo "$(date +%s.%N) $start" | awk '{printf "%.1f", $1 - $2}')

# Afterwards: no worker left, every row as expected.
stray=$(pgrep -f "batch-worker --dir $work/out" | wc -l || true)
ok=0; failed_bad=0; wrong=0; failed_good=0; no_reason=0
for ((i = 0; i < count; i++)); do
  name=$(printf "a%03d" "$i")
  row=$(grep "^$name," "$work/out/summary.csv" || true)
  status=$(echo "$row" | cut -d, -f2)
  if [ $((i % 10)) -eq 9 ]; then
    if [ "$status" = failed ]; then
      failed_bad=$((failed_bad + 1))
      reason=$(echo "$row" | cut -d, -f13-)
      [ -z "$reason" ] && no_reason=$((no_reason + 1))
    fi
  else
    if [ "$status" = ok ] && "$kinex" compare "$work/in/$name/truth.json" "$work/out/$name/model.json" > /dev/null 2>&1; then
      ok=$((ok + 1))
    elif [ "$status" = ok ]; then
      wrong=$((wrong + 1))
      echo "soak: $name ($(basename "$(ls -d "$work/in/$name")")): model differs from its truth" >&2
    else
      failed_good=$((failed_good + 1))
      echo "soak: $name: $row" >&2
    fi
  fi
done
temporaries=$(find "$work/out" -name '.kinex-tmp-*' | wc -l)

# Memory: the first and last fifth of the samples, and the largest.
read -r rss_first rss_last rss_max < <(awk '{ v[NR] = $2 } END {
  k = int(NR / 5); if (k < 1) k = 1;
  for (i = 1; i <= k; i++) a += v[i]; for (i = NR - k + 1; i <= NR; i++) b += v[i];
  m = 0; for (i = 1; i <= NR; i++) if (v[i] > m) m = v[i];
  printf "%.1f %.1f %.1f\n", a / k / 1024, b / k / 1024, m / 1024 }' "$work/rss")

echo "| assemblies | malformed | jobs | exit | seconds | good and right | good but wrong | good but failed | bad failed with a reason | bad without a reason | unreaped workers seen at once (max) | stray workers | temporaries left | batch RSS first fifth MiB | last fifth MiB | max MiB |"
echo "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
echo "| $count | $bad | $jobs | $code | $secs | $ok | $wrong | $failed_good | $((failed_bad - no_reason)) | $no_reason | $zombies_max | $stray | $temporaries | $rss_first | $rss_last | $rss_max |"
verdict=met
[ "$code" -eq 4 ] && [ "$ok" -eq $((count - bad)) ] && [ "$failed_bad" -eq "$bad" ] && [ "$no_reason" -eq 0 ] &&
  [ "$stray" -eq 0 ] && [ "$temporaries" -eq 0 ] || verdict="NOT met"
echo "soak: every good assembly right, every bad one failed with its reason, nothing left over: $verdict"
