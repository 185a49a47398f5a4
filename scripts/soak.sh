#!/usr/bin/env bash
# Soak test, outside the normal suite (docs/reliability.md): MINUTES (default 120) of hostile actions
# (uniform random, saturating at +-50 x the action scale, bang-bang chatter) on ENVS envs (default 64)
# of the tracking task with every DR term on and wider than the training ranges, through
# `mimicpool env soak`: no NaN/inf in any buffer, physics resets counted, resident memory sampled (it may not
# grow by more than 32 MB after the first minute). Exit status 1 on a failure. Usage: scripts/soak.sh [MINUTES] [ENVS]
set -euo pipefail
cd "$(dirname "$0")/.."
MINUTES="${1:-120}"
ENVS="${2:-64}"
BIN=build/trainer/mimicpool
[ -x "$BIN" ] || bash scripts/build.sh mimicpool
DATA=runs/data/g1_default.h5
[ -f "$DATA" ] || "$BIN" motion synth --no-infeasible --out "$DATA"
# Wider than configs/tasks/tracking_g1.toml's ranges: low friction, heavy pushes, weak and delayed motors.
exec "$BIN" env soak --minutes "$MINUTES" --envs "$ENVS" --motions "$DATA" \
  --set 'domain_randomization.friction.range=[0.05, 2.5]' \
  --set 'domain_randomization.push_interval.range=[1.0, 2.0]' \
  --set 'domain_randomization.push_interval.max_velocity=1.5' \
  --set 'domain_randomization.motor_strength.range=[0.6, 1.2]' \
  --set 'domain_randomization.control_delay.range=[0.0, 0.08]' \
  --set 'domain_randomization.torque_noise.range=[0.0, 0.3]'
