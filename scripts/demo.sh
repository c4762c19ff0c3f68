#!/usr/bin/env bash
# `make demo`: the calibration pipeline on the bundled sample data. Writes into out/.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p out
rm -f out/dentibot.toml
step() { printf '\n\033[1m== %s\033[0m\n' "$*"; }

# --- section:kinematics ---
step "Forward kinematics: the flange at the zero pose (REFERENCE test vector: 190, 0, 308 mm; 0, 90, 0 deg)"
dentical fk --joints 0,0,0,0,0,0
step "The tool tip with a SetTrf, flange pointing down"
dentical fk --joints 0,0,0,0,90,0 --trf 79.9,0.1,77.9,0,0,0
step "Jacobian in the tool frame, and a wrist singularity"
dentical jacobian --joints 10,-20,30,0,45,0 --frame tool --trf 79.9,0.1,77.9,0,0,0
dentical jacobian --joints 0,0,0,0,0,0 --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print("sigma_min", d["sigma_min"], "near", d["singularity"]["near"])'

# --- section:tcp ---

# --- section:gravity ---

step "Calibration profile carried to the next step"
if [ -f out/dentibot.toml ]; then dentical profile show out/dentibot.toml; fi
