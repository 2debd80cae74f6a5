# Calibrate the emulated muscle rig to the thesis's tables (hil calibrate, docs/calibration.md).
# Every law runs as the thesis ran it (its 20-point regressions: thesis-muscles-thesis-estimators.yaml);
# the fit sees only the SMC and B-SMC rows and reports the DAB-SMC rows of Tables 7.2-7.4 apart.
# The controllers keep their nominal model (Table 4.1): the fitted values go to the rig's `identified:`.
#
# Run it:   hil calibrate configs/calibration/muscles-thesis.yaml --trials 40 --jobs 2 --out runs/cal-muscles
name: muscles-thesis
description: >-
  The muscle rig fitted to the thesis's SMC and B-SMC rows (Table 7.4), the DAB-SMC rows of Tables
  7.2-7.4 held out; every law with the thesis's estimators.
rig: ../rigs/muscles.yaml
campaign: ../campaigns/thesis-muscles-thesis-estimators.yaml
train: ["smc-*", "dabsmc-nohc-*"]
held_out: ["dabsmc-sine*", "dabsmc-multistep*", "dabsmc-pwm*"]
metrics: [rmse, sse]
seeds: 1
parameters:
  friction.F_c: {low: 5.0, high: 60.0}           # N per muscle, nominal 20
  friction.F_s: {low: 5.0, high: 80.0}           # N, nominal 10
  friction.sigma_2: {low: 3.0, high: 200.0, log: true}    # N s/m, nominal 15
  valve.dead_time: {low: 0.0, high: 0.008}       # s, nominal 0
  gas.line_resistance: {low: 0.0, high: 2.0e+7}   # Pa s/kg, nominal 0
  sensors.pressure_delay: {low: 0.0, high: 0.005}   # s, nominal 0
  muscles.torque_arms: {choices: [thesis, energy]}
sampler: {seed: 1, startup_trials: 12}
