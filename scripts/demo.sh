#!/usr/bin/env bash
# `make demo`: the calibration pipeline on the bundled sample data. Writes into out/.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p out
rm -f out/dentibot.toml
step() { printf '\n\033[1m== %s\033[0m\n' "$*"; }

# --- kinematics ---
step "Forward kinematics: the flange at the zero pose (docs/kinematics.md#test-vectors: 190, 0, 308 mm; 0, 90, 0 deg)"
dentical fk --joints 0,0,0,0,0,0
step "The tool tip with a SetTrf, flange pointing down"
dentical fk --joints 0,0,0,0,90,0 --trf 79.9,0.1,77.9,0,0,0
step "Jacobian in the tool frame, and a wrist singularity"
dentical jacobian --joints 10,-20,30,0,45,0 --frame tool --trf 79.9,0.1,77.9,0,0,0
dentical jacobian --joints 0,0,0,0,0,0 --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print("sigma_min", d["sigma_min"], "near", d["singularity"]["near"])'
step "Cross-check: numpy vs sympy-generated code vs Pinocchio vs finite differences"
dentical kinematics check --n 200

# --- tcp ---
step "TCP of the long (working) file from 12 touches; saved as [tcp.long], residual plot"
dentical tcp data/sample_poses/tcp_long_12.csv --profile out/dentibot.toml --name long \
  --plot out/tcp_long_residuals.png -o out/tcp_long.json
step "TCP of the short file (the same recording as joints would give the same tip)"
dentical tcp data/sample_poses/tcp_short_12.csv --profile out/dentibot.toml --name short --json \
  | python3 -c 'import json,sys; d=json.load(sys.stdin); print("short tip", [round(v, 3) for v in d["tcp"]], "mm, 1σ", [round(v, 3) for v in d["sigma_tcp"]], "mm")'
step "The design document's 4-point set: it works, with a warning and a wider 1σ"
dentical tcp data/sample_poses/tcp_4pose.csv --json \
  | python3 -c 'import json,sys; d=json.load(sys.stdin); print("4-pose tip", [round(v, 3) for v in d["tcp"]], "mm, 1σ", [round(v, 3) for v in d["sigma_tcp"]], "mm")'
step "A third of the touches slipped: flagged by default, rejected with --robust"
dentical tcp data/sample_poses/tcp_outliers_12.csv --json > /dev/null
dentical tcp data/sample_poses/tcp_outliers_12.csv --robust --plot out/tcp_outliers_residuals.png
step "Insertion axis from [tcp.long] and [tcp.short] → SetTrf line, saved as [axis]"
dentical axis --profile out/dentibot.toml
step "Three file lengths fitted as a line: a tighter angle"
dentical axis --tips data/sample_poses/tcp_short_12.csv:21 --tips data/sample_poses/tcp_long_12.csv:25 \
  --tips data/sample_poses/tcp_xlong_12.csv:31 --tip 25 --json \
  | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["settrf"], " 1σ %.2f deg" % d["sigma_deg"])'

# --- gravity ---
step "Plan 16 static poses for the gravity fit: tip (TRF from [axis]) in a box, no singularities"
dentical gravity-plan -k 16 --profile out/dentibot.toml -o out/gravity_poses.csv
step "Fit tool weight and sensor bias on the 16-pose sample; saved as [gravity], residual plot"
dentical gravity-fit data/sample_gravity/static.csv --profile out/dentibot.toml \
  --plot out/gravity_residuals.png
step "Check on poses the fit has not seen (--holdout 3), and a base-tilt check (--model tilt)"
dentical gravity-fit data/sample_gravity/static.csv --holdout 3 --json \
  | python3 -c 'import json,sys; d=json.load(sys.stdin); h=d["holdout"]; print("fit RMS %.1f mN, held-out poses %s RMS %.1f mN" % (1e3*d["rms_force_N"], h["poses"], 1e3*h["rms_force_N"]))'
dentical gravity-fit data/sample_gravity/static.csv --model tilt --json \
  | python3 -c 'import json,sys; d=json.load(sys.stdin); print("base tilt %.2f ± %.2f deg (none simulated)" % (d["tilt_deg"], d["sigma"]["tilt_deg"]))'
step "A drifting bias, fitted with --drift (true drift 3, -2, 4 mN/min)"
dentical gravity-fit data/sample_gravity/static_drift.csv --drift --json \
  | python3 -c 'import json,sys; d=json.load(sys.stdin)["drift"]; print("force drift", [round(v, 1) for v in d["force_mN_per_min"]], "± %.1f mN/min" % d["sigma_force_mN_per_min"][0])'
step "Refused: every pose a spin of J1 about the vertical (rank 6/10)"
printf 'j1,j2,j3,j4,j5,j6,fx,fy,fz,tx,ty,tz\n' > out/gravity_spin.csv
for j1 in -60 -30 0 30 60; do printf '%s,10,20,30,40,50,0.1,0.2,-1.6,0.01,0.02,0\n' "$j1" >> out/gravity_spin.csv; done
dentical gravity-fit out/gravity_spin.csv || echo "(exit $?, as intended)"

step "Calibration profile carried to the next step"
if [ -f out/dentibot.toml ]; then dentical profile show out/dentibot.toml; fi

step "A stale [axis] is named: the long tip solved again, in a copy of the profile"
cp out/dentibot.toml out/stale.toml
dentical tcp data/sample_poses/tcp_outliers_12.csv --robust --profile out/stale.toml --name long --json > /dev/null
dentical fk --joints 0,0,0,0,90,0 --profile out/stale.toml -o - > /dev/null
step "Bad input never costs data: a recording named as its own output is refused, untouched"
dentical tcp data/sample_poses/tcp_long_12.csv -o data/sample_poses/tcp_long_12.csv || echo "(exit $?, as intended)"

# --- run ---
step "Drag the tool on the simulated rig: a hand pulls it toward a moving target"
dentical run --sim --mode drag --duration 5 --profile out/dentibot.toml
step "Drill a simulated canal: tare, pecking, self-alignment, auto-reverse; logged"
dentical run --sim --mode drill --profile out/dentibot.toml --log out/drill.csv --log-every 10
step "Inject a sensor dropout: a safe stop, its reason, exit code 3"
dentical run --sim --mode drill --profile out/dentibot.toml --duration 20 --inject sensor-dropout --json \
  | python3 -c 'import json,sys; d=json.load(sys.stdin); print("stop:", d["stop_reason"], "-", d["detail"])' || true

# --- plots, replay, logbook, experiments ---
step "Plot the drilling log: forces, depth, current with reversals, states"
dentical plot out/drill.csv -o out/drill.png
step "Replay a recorded motor-current trace through the rotation guard (7 jams, 8 artefacts, a burst that retracts)"
dentical replay rotation data/sample_traces/rotation_trace.csv --plot out/replay_rotation.png -o out/rotation_states.csv
step "The same session recorded at 100 Hz: the same reversals"
dentical replay rotation data/sample_traces/rotation_trace_100hz.csv --json \
  | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["n_reversals"], "reversals at", [e["t_s"] for e in d["reversals"]], "s;", d["spikes_ignored"], "spikes ignored;", d["retracts"], "retract")'
step "Replay a recorded drag log through the live drag controller, then tune it offline"
dentical replay admittance data/sample_drag/drag_log.csv --profile data/sample_drag/dentibot.toml
dentical replay admittance data/sample_drag/drag_log.csv --profile data/sample_drag/dentibot.toml \
  --damping 30 --mass 1.5 -o out/drag_replay.csv --json \
  | python3 -c 'import json,sys; d=json.load(sys.stdin); print("lighter admittance: max speed %.1f mm/s, clamped on %d of %d rows" % (d["max_speed_mm_s"], d["clamped_rows"], d["n_rows"]))'
step "A file logbook: two drills with file DEMO-1, then its history"
export DENTICAL_LOGBOOK="$PWD/out/logbook.sqlite"   # keep the demo out of the user's own logbook
rm -f "$DENTICAL_LOGBOOK"
dentical run --sim --mode drill --profile out/dentibot.toml --file-id DEMO-1 --seed 0 --rate 500 > /dev/null
dentical run --sim --mode drill --profile out/dentibot.toml --file-id DEMO-1 --seed 1 --rate 500 > /dev/null
dentical files
step "Chapter 6 in simulation: auto-reverse against the bare motor on the same canals"
dentical experiment repetitive --trials 4 --profile out/dentibot.toml --plot out/repetitive.png
step "Chapter 6: drag tracking over a small grid of M and B"
dentical experiment admittance --mass 2,5 --damping 50,100 --trials 1 --duration 5 --plot out/admittance.png
step "The real rig's commands, rehearsed against protocol-level fakes of the Meca500 and the Net F/T"
python3 scripts/rehearse.py out/dentibot.toml || echo "(a stop against the fakes: see docs/hardware.md#timing)"
