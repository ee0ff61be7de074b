#!/bin/bash
# The hierarchical family with the full reward set at the default initial noise (log-std -1)
# and at rsl_rl's (log-std 0), then one frozen evaluation against the planner on held-out seeds.
# Build first: cargo build --release -p learner -p league-cli (B= another folder of binaries).
set -e
cd "$(dirname "$0")/../.."
B=${B:-target/release}
mkdir -p out/train
for s in -1 0; do
  d=out/train/hier-std$s
  start=$SECONDS
  "$B/learner" train --family hierarchical --init-log-std=$s --arenas 32 --steps 24 \
    --updates 300 --condition original --save-every 50 --out $d > $d.log 2>&1
  echo "log-std $s: $((SECONDS - start)) s wall (log $d.log)"
done
"$B/league" eval --serves 500 --seed 777000 --condition original --out out/train/hier-std-eval \
  --players planner,policy:out/train/hier-std-1/policy.safetensors,policy:out/train/hier-std0/policy.safetensors
