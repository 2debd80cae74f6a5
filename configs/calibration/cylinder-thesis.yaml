# Calibrate the emulated cylinder rig to the thesis's tables (hil calibrate, docs/calibration.md).
# Every law runs as the thesis ran it (its 20-point regressions: thesis-cylinder-thesis-estimators.yaml);
# the fit sees only the PID, SMC and B-SMC rows and reports the DAB-SMC rows of Tables 6.3-6.5 apart.
# The controllers keep their nominal model (Table 4.1): the fitted values go to the rig's `identified:`.
#
# Run it:   hil calibrate configs/calibration/cylinder-thesis.yaml --trials 40 --jobs 2 --out runs/cal-cylinder
name: cylinder-thesis
description: >-
  The cylinder rig fitted to the thesis's PID, SMC and B-SMC rows (Table 6.5), the DAB-SMC rows of
  Tables 6.3-6.5 held out; every law with the thesis's estimators.
rig: ../rigs/cylinder.yaml
campaign: ../campaigns/thesis-cylinder-thesis-estimators.yaml
train: ["pid-*", "smc-*", "dabsmc-nofc-*"]
held_out: ["dabsmc-sine*", "dabsmc-multistep*", "dabsmc-pwm*"]
metrics: [rmse, sse]
seeds: 1
parameters:
  friction.F_c: {low: 15.0, high: 80.0}          # N, nominal 32.9 (LuGre identification of the thesis)
  friction.F_s: {low: 20.0, high: 100.0}         # N, nominal 38.5
  friction.sigma_2: {low: 10.0, high: 400.0, log: true}   # N s/m, nominal 40
  valve.dead_time: {low: 0.0, high: 0.008}       # s, nominal 0 (not published for the MPYE)
  gas.line_resistance: {low: 0.0, high: 2.0e+7}   # Pa s/kg, nominal 0 (the thesis gives no line data)
  sensors.pressure_delay: {low: 0.0, high: 0.005}   # s, nominal 0
  beam.load_mass_basis: {choices: [external, total]}
sampler: {seed: 1, startup_trials: 12}
