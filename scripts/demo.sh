#!/usr/bin/env bash
# `make demo`: the calibration pipeline on the bundled sample data. Writes into out/.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p out
rm -f out/dentibot.toml
step() { printf '\n\033[1m== %s\033[0m\n' "$*"; }

# --- section:kinematics ---

# --- section:tcp ---

# --- section:gravity ---

step "Calibration profile carried to the next step"
if [ -f out/dentibot.toml ]; then dentical profile show out/dentibot.toml; fi
