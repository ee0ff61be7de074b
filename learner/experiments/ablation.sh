#!/bin/bash
# The 2x2 ablation on the flat family: observation (reactive, predictive) x touchpoint shaping
# (plain, predictive), one budget, then one frozen evaluation on held-out seeds.
# Build first: cargo build --release -p learner -p league-cli (B= another folder of binaries).
# UPDATES= sets the budget per cell (default 200 updates of 1,536 samples).
set -e
cd "$(dirname "$0")/../.."
B=${B:-target/release}
mkdir -p out/ablation
for fam in flat-reactive flat-predictive; do
  for sh in plain predictive; do
    d=out/ablation/$fam-$sh
    start=$SECONDS
    "$B/learner" train --family $fam --shaping $sh --arenas 32 --steps 24 --updates ${UPDATES:-200} \
      --condition narrowed --save-every 100 --out $d > $d.log 2>&1
    echo "$fam $sh: $((SECONDS - start)) s wall (log $d.log)"
  done
done
p=out/ablation
"$B/league" eval --serves 500 --seed 777000 --condition narrowed --out $p/eval-narrowed \
  --players policy:$p/flat-reactive-plain/policy.safetensors,policy:$p/flat-reactive-predictive/policy.safetensors,policy:$p/flat-predictive-plain/policy.safetensors,policy:$p/flat-predictive-predictive/policy.safetensors
