#!/bin/bash
# Time to solution (verification/implicit_at_scale.md): a 3D 2FD sine mode along a long box
# (a slow mode, many explicit steps), run with explicit RK2, RKL2 and implicit AMG-CG / Jacobi-CG.
# Usage: verification/implicit_at_scale.sh [OUT_DIR]   (after cargo build --release)
REPO="$(cd "$(dirname "$0")/.." && pwd)"
B="$REPO/target/release/sphdiff"
OUT="${1:-$REPO/out/implicit_at_scale}"
mkdir -p "$OUT" && cd "$OUT"
mk() { # name stepper extra-lines...
  local name=$1; shift
  sed -e 's/^n = 24 .*/n = 200/' -e 's/^jitter = 0.0 .*/jitter = 0.1/' \
      -e 's/^box = .*/box = [[0.0, 10.0], [0.0, 1.0], [0.0, 1.0]]/' \
      -e 's/^wave = \[1, 1, 1\].*/wave = [1, 0, 0]/' -e 's/^t_end = 0.01/t_end = 7.6/' \
      -e 's/^every = 0.0025 .*/every = 7.6/' -e "s/^name = \"sine_3d\"/name = \"$name\"/" \
      -e "s#^dir = .*#dir = \"out/$name\"#" \
      -e '/^integrator = /d' -e '/^stepper = /d' "$REPO/fixtures/scenes/sine_3d.toml" > $name.toml
  python3 - "$name.toml" "$@" <<'PY'
import sys
p=sys.argv[1]; extra=sys.argv[2:]
s=open(p).read()
s=s.replace("[time]\n","[time]\n"+"\n".join(extra)+"\n",1)
open(p,'w').write(s)
PY
}
mk explicit_rk2 'stepper = "explicit"' 'integrator = "rk2"'
mk rkl2_dt0.5 'stepper = "rkl2"' 'dt = 0.5'
mk rkl2_dt2 'stepper = "rkl2"' 'dt = 2.0'
for dt in 0.076 0.19 0.76; do
  for s in amg cg; do mk be_${s}_dt$dt 'stepper = "implicit"' "dt = $dt" "solver = \"$s\""; done
done
mk cn_amg_dt0.76 'stepper = "implicit"' 'dt = 0.76' 'theta = 0.5' 'solver = "amg"'
mk cn_amg_dt0.19 'stepper = "implicit"' 'dt = 0.19' 'theta = 0.5' 'solver = "amg"'
for f in *.toml; do
  n=${f%.toml}
  [ "$n" = base ] && continue
  $B run $f --force > $n.log 2>&1 || echo "$n failed" >> failed.txt
done
python3 - <<'PY'
import json,glob,os
rows=[]
for d in sorted(glob.glob('out/*/summary.json')):
    s=json.load(open(d)); n=os.path.basename(os.path.dirname(d))
    rows.append((s['wall_seconds'], n, s['stepper'], s.get('solver') or '', s['steps'], s.get('linear_iterations') or '', s.get('setup_seconds'), s['l2'], s.get('dt_max'), s['n_particles'], s.get('peak_memory_bytes')))
print('| run | stepper | solver | steps | Krylov+Picard iterations | setup s | wall s | l2 error | dt | peak MB |')
print('|---|---|---|---|---|---|---|---|---|---|')
for r in sorted(rows):
    print(f"| {r[1]} | {r[2]} | {r[3]} | {r[4]} | {r[5]} | {'' if r[6] is None else f'{r[6]:.2f}'} | {r[0]:.1f} | {r[7]:.3e} | {r[8]:.3g} | {r[10]/1e6:.0f} |")
print('particles', rows[0][9])
PY
