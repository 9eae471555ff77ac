#!/usr/bin/env bash
# The PySPH side-by-side of BENCHMARKS.md (issue 14): the same 2D periodic sine, 128², Brookshaw,
# 656 forward-Euler steps, timed start to end in one session. Needs a release build and PySPH
# 1.0b2 in a venv (`python -m venv V && V/bin/pip install pysph==1.0b2`, about 7 min to compile).
#   scripts/pysph_compare.sh V/bin/python [RUNS]
set -euo pipefail
py=${1:?usage: scripts/pysph_compare.sh PYSPH_PYTHON [RUNS]}
runs=${2:-3}
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=$repo/target/release/sphdiff
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
grep -m1 "model name" /proc/cpuinfo
echo "cores: $(nproc)"
# The first PySPH run of each mode compiles the equations into ~/.pysph; it is not timed.
for mode in "" --openmp; do
    (cd "$work" && "$py" "$repo/scripts/pysph_brookshaw.py" --disable-output $mode > /dev/null 2>&1)
done
wall() { local s e; s=$(date +%s.%N); "$@" > "$work/last.txt" 2>&1; e=$(date +%s.%N); echo "$e - $s" | bc; }
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
row() { # label, command...
    local label=$1; shift
    local times=()
    for _ in $(seq "$runs"); do times+=("$(wall "$@")"); done
    local m; m=$(printf '%s\n' "${times[@]}" | median)
    echo "$label median ${m} s of ${runs}: ${times[*]}"
    eval "T_${label//[^a-zA-Z0-9]/_}=$m"
}
cd "$work"
row pysph_serial "$py" "$repo/scripts/pysph_brookshaw.py" --disable-output
grep "^pysph" "$work/last.txt"
row pysph_openmp "$py" "$repo/scripts/pysph_brookshaw.py" --disable-output --openmp
grep "^pysph" "$work/last.txt"
for threads in 1 2; do
    for cache in auto off; do
        sed "s/^cache = .*/cache = \"$cache\"/" "$repo/scripts/pysph_sine_2d.toml" > "$work/s.toml"
        row "sphdiff_t${threads}_${cache}" "$bin" run "$work/s.toml" --out "$work/out" --force --threads "$threads"
        python3 -c "import json; d=json.load(open('$work/out/summary.json')); print('sphdiff steps', d['steps'], 'l2', d['l2'], 'cache', d['cache'], 'wall_seconds', d['wall_seconds'])"
    done
done
echo "ratio pysph_serial / sphdiff (2 threads, cache auto): $(echo "$T_pysph_serial / $T_sphdiff_t2_auto" | bc -l)"
echo "ratio pysph_openmp / sphdiff (2 threads, cache auto): $(echo "$T_pysph_openmp / $T_sphdiff_t2_auto" | bc -l)"
echo "ratio pysph_serial / sphdiff (1 thread, cache off):   $(echo "$T_pysph_serial / $T_sphdiff_t1_off" | bc -l)"
