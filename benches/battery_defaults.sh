#!/bin/bash
# The battery with the default settings (docs/reliability.md#battery): per run
# margin, seed, status, min d, min agent d, fallbacks, deferred plans, encounter
# pairs, crowded steps, converged step. `cargo build --release` first, then
# `benches/battery_defaults.sh > out.txt` from the repository; `STEPS=1000
# MARGINS=0 benches/battery_defaults.sh` measures arrival.
D=${DSMPC:-$PWD/target/release/dsmpc}
STEPS=${STEPS:-150}
MARGINS=${MARGINS:-0 0.3}
cd "$(mktemp -d)"
for margin in $MARGINS; do
for s in $(seq 1 100); do
  if [ "$margin" = "0" ]; then $D gen random --seed $s --out g.toml >/dev/null; else $D gen random --seed $s --margin $margin --out g.toml > /dev/null; fi
  $D run g.toml --steps $STEPS --out r >/dev/null 2>&1
  python3 -c "
import json;m=json.load(open('r/metrics.json'))
print('$margin',$s,m['status'],m['min_d'],m['min_agent_d'],m['fallbacks'],m['deferred_plans'],m['encounter_pairs'],m['crowded_steps'],m['converged_step'])"
done; done
