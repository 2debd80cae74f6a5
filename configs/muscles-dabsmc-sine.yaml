# DAB-SMC + ESO on the muscles, 5/3 valve, 2.2 kg, 0.1 Hz sine of 0.1 rad (thesis Tables 7.2/7.4, nominal row).
# Thesis gains (Table 7.1); estimators for the emulator's encoder: the force-balance acceleration and
# a 1 Hz motion observer (ESO: a third-order extended-state observer) instead of the double regression (why: docs/controllers.md;
# the thesis's own estimators: configs/muscles-dabsmc-thesis-sine.yaml).
# Run it:   hil run configs/muscles-dabsmc-sine.yaml --endpoint inproc://
# Campaign overrides: --set reference.frequency_hz=0.2, --set rig.load_mass=3.3 (rig and model),
#   --set rig.load_mass=3.3 --set controller.model.load_mass=2.2 (load mismatch).
name: muscles-dabsmc-sine
description: "DAB-SMC + ESO on the muscles, 5/3 valve, 2.2 kg, 0.1 Hz sine of 0.1 rad (thesis Tables 7.2/7.4, nominal row)."
seed: 1
rig:
  actuator: muscles
  valves: "5/3"
  load_mass: 2.2        # kg; controller.model.load_mass defaults to this
controller:
  kind: dabsmc
  gains: {k1: 15.0, k2: 7.0, k3: 10.0, Gamma1: 0.001, Gamma2: 0.02, G: 30.0, Phi: 10.0, gamma0: 7e-05, gamma1: 7e-05, gamma12: 7e-05}
  options: {motion_observer_hz: 1.0}
reference:
  kind: sine
  amplitude: 0.1        # rad
  frequency_hz: 0.1
estimator:
  interpolate_encoder: true
  velocity: {kind: regression, n: 20}
  acceleration: {kind: model, n: 20}
loop:
  rate_hz: 1000
  duration_s: 20
driver:
  endpoint: spawn://         # a rigsim process for the run; inproc://, tcp://HOST:PORT or a serial device also work
  mode: lockstep
