#!/bin/bash
# Generator kinds read from clouds through the command line, against their truth:
#   bench/cloud_kinds.sh [-k KINEX] [-s SEEDS] [-n NOISE] KIND... [-- SAMPLE-OPTIONS...]
# For each kind and seed 1..SEEDS: `kinex synth KIND --seed S`, `kinex sample` with Gaussian noise of NOISE
# (default 0.005) times the smallest true joint radius (5.5 mm where no joint has one) and the same seed,
# plus SAMPLE-OPTIONS (--views, --outliers, --normals, --points), `kinex extract` of the clouds and
# `kinex compare truth.json cloud.json --deg 0.1` (default --dist: twice the larger tolerance). One line per
# case (the compare verdicts), then the count of cases whose compare exited 0.
set -u
kinex=build/cli/kinex seeds=5 noise=0.005
while getopts "k:s:n:" o; do
  case $o in
    k) kinex=$OPTARG ;;
    s) seeds=$OPTARG ;;
    n) noise=$OPTARG ;;
    *) exit 2 ;;
  esac
done
shift $((OPTIND - 1))
kinds=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do kinds+=("$1"); shift; done
[ $# -gt 0 ] && shift
[ ${#kinds[@]} -gt 0 ] || { echo "usage: $0 [-k KINEX] [-s SEEDS] [-n NOISE] KIND... [-- SAMPLE-OPTIONS...]" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
ok=0 all=0
for kind in "${kinds[@]}"; do
  for seed in $(seq 1 "$seeds"); do
    d=$work/$kind-$seed
    "$kinex" synth "$kind" -o "$d/mesh" --seed "$seed" 2>/dev/null || { echo "$kind seed $seed: synth failed"; continue; }
    r=$(grep -o '"radius": [0-9.e+-]*' "$d/mesh/truth.json" | awk '{print $2}' | sort -g | head -1)
    sigma=$(awk -v r="${r:-5.5}" -v f="$noise" 'BEGIN { printf "%.6g", r * f }')
    "$kinex" sample "$d/mesh" -o "$d/cloud" --noise "$sigma" --seed "$seed" "$@" 2>"$d/sample.log" || { echo "$kind seed $seed: sample failed"; continue; }
    "$kinex" extract "$d/cloud" -o "$d/cloud.json" 2>"$d/extract.log" || { echo "$kind seed $seed: extract failed"; continue; }
    "$kinex" compare "$d/mesh/truth.json" "$d/cloud.json" --deg 0.1 >"$d/compare.txt" 2>&1
    rc=$?
    all=$((all + 1))
    [ $rc -eq 0 ] && ok=$((ok + 1))
    echo "$kind seed $seed sigma $sigma: $(awk 'NR > 1 && !/^(no )?match/ { v = ""; for (i = 8; i <= NF; ++i) v = v " " $i; printf "angle %s offset %s,%s; ", $5, $6, v }' "$d/compare.txt")exit $rc"
  done
done
echo "$ok of $all cases match the truth within 0.1 degrees"
