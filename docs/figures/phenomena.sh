#!/bin/sh
# The figures of docs/PHENOMENA.md, exactly as generated (run from the repository root after
# `make`, i.e. with .venv installed).  About 20 minutes on the shared 2-core machine (the absorbers' five: 10).
set -e
T=.venv/bin/rotor-twin
D=docs/figures
# bifurcation diagrams in the detuning sigma, without control, weak PD, tuned PD (MODEL.md §3)
$T bifurcation --preset off_quasi     --param sigma --range -0.15 1.2 --points 136 --sweep both --out $D --name bifurcation-off-sigma --no-progress
$T bifurcation --preset pd_weak_quasi --param sigma --range -0.15 1.2 --points 136 --sweep both --out $D --name bifurcation-pd_weak-sigma --no-progress
$T bifurcation --preset pd_tuned      --param sigma --range -0.4 1.2 --points 161 --sweep both --out $D --name bifurcation-pd_tuned-sigma --no-progress
# the regime windows, magnified
$T bifurcation --preset off_quasi     --param sigma --range -0.075 -0.03 --points 91  --sweep both --out $D --name bifurcation-off-sigma-zoom --no-progress
$T bifurcation --preset pd_weak_quasi --param sigma --range -0.05 0.05   --points 101 --sweep both --out $D --name bifurcation-pd_weak-sigma-zoom --no-progress
# the other swept groups: eccentricity (claim 1); derivative gain and asymmetry at the controlled
# natural frequency Ω̄ = 0.87, and proportional gain (claim 5)
$T bifurcation --preset off_quasi --set Omega=0.85 --param f --range 0.02 0.4 --points 39 --sweep both --out $D --name bifurcation-off-f --no-progress
$T bifurcation --preset pd_tuned --set Omega=0.87 --param kd      --range 0.02 1.0 --points 50 --sweep both --out $D --name bifurcation-pd_tuned-kd --no-progress
$T bifurcation --preset pd_tuned --param kp      --range 0.0 2.0  --points 41 --sweep both --out $D --name bifurcation-pd_tuned-kp --no-progress
$T bifurcation --preset pd_tuned --set Omega=0.87 --param lambda1 --range 0.0 0.95 --points 39 --sweep both --out $D --name bifurcation-pd_tuned-lambda1 --no-progress
# one figure per regime (orbit, Poincaré map, spectrum), and the tuned PD
for p in off_period3 off_quasi off_chaos pd_weak_period3 pd_weak_quasi pd_weak_chaos pd_tuned; do
  $T orbit --preset $p --revs 600 --out $D/orbit-$p.png
done
# the same magnified window coloured by the sliding-window classifier (rotor_monitor.motion.classifier)
$T bifurcation --preset off_quasi --param sigma --range -0.075 -0.03 --points 91 --sweep both --classes window --out $D --name bifurcation-off-sigma-zoom-window --no-progress
$T bifurcation --preset pd_weak_quasi --param sigma --range -0.05 0.05 --points 101 --sweep both --classes window --out $D --name bifurcation-pd_weak-sigma-zoom-window --no-progress
# waterfalls: steady-state spectra over the sigma sweep (coils off), and a recorded run-up of the
# lockstep twin through the rub onset (the simulator's speed ramp, run_up_s), also as waterfall-runup-off_quasi.rrd
$T waterfall --preset off_quasi --param sigma --range -0.15 1.2 --points 55 --out $D --name waterfall-off-sigma --no-progress
$T run --preset off_quasi --run-up 10 --duration 12 --lockstep --out runs/runup-off_quasi
$T waterfall --bag runs/runup-off_quasi/bag --out $D --name waterfall-runup-off_quasi --no-progress
# a motor's magnetic pull (MODEL.md §5.1): the field current I_j swept, coils off (from the chaotic
# off_chaos point) and under the tuned PD; the stator offset is in tests/unit/test_plant_extensions.py
$T bifurcation --preset off_chaos --param motor.field_current_a --range 0 6 --points 61 --sweep both --out $D --name bifurcation-off_chaos-field_current --no-progress
$T bifurcation --preset pd_tuned  --param motor.field_current_a --range 0 8 --points 41 --sweep both --out $D --name bifurcation-pd_tuned-field_current --no-progress
# passive absorbers on the rubbing rotor (MODEL.md §5.3): the clearance (the air gap c0, coils off) swept
# without an absorber, with a TMD and with an NES, and the maps clearance x TMD / NES stiffness of the motion class
$T bifurcation --preset off_chaos     --param amb.air_gap_m --range 1e-4 8e-4 --points 36 --sweep both --out $D --name bifurcation-off_chaos-clearance --no-progress
$T bifurcation --preset off_chaos_tmd --param amb.air_gap_m --range 1e-4 8e-4 --points 36 --sweep both --out $D --name bifurcation-off_chaos_tmd-clearance --no-progress
$T bifurcation --preset off_chaos_nes --param amb.air_gap_m --range 1e-4 8e-4 --points 36 --sweep both --out $D --name bifurcation-off_chaos_nes-clearance --no-progress
$T map --preset off_chaos_tmd --x amb.air_gap_m 1e-4 8e-4 12 --y absorber.stiffness_n_per_m 1.5e4 4.5e4 6 --out $D --name regime-map-off_chaos_tmd-clearance-stiffness
$T map --preset off_chaos_nes --x amb.air_gap_m 1e-4 8e-4 12 --y absorber.cubic_stiffness_n_per_m3 1e10 2.01e12 6 --out $D --name regime-map-off_chaos_nes-clearance-cubic_stiffness
rm -f $D/regime-map-off_chaos_*.checkpoint.jsonl  # the maps' checkpoints are not kept (an interrupted run resumes)
