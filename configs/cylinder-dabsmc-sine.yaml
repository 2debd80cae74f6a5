# DAB-SMC + ESO on the cylinder, 5/3 valve, 9 kg, 0.1 Hz sine of 0.1 m (thesis Tables 6.3/6.5, nominal row).
# Thesis gains (Table 6.1); estimators for the emulator's encoder: the force-balance acceleration and
# a 4 Hz motion observer (ESO: a third-order extended-state observer) instead of the double regression (why: docs/controllers.md;
# the thesis's own estimators: configs/cylinder-dabsmc-thesis-sine.yaml).
# Run it:   hil run configs/cylinder-dabsmc-sine.yaml --endpoint inproc://
# Campaign overrides: --set reference.frequency_hz=0.2, --set rig.load_mass=16 (rig and model),
#   --set rig.load_mass=16 --set controller.model.load_mass=9 (load mismatch).
name: cylinder-dabsmc-sine
description: "DAB-SMC + ESO on the cylinder, 5/3 valve, 9 kg, 0.1 Hz sine of 0.1 m (thesis Tables 6.3/6.5, nominal row)."
seed: 1
rig:
  actuator: cylinder
  valves: "5/3"
  load_mass: 9.0        # kg; controller.model.load_mass defaults to this
controller:
  kind: dabsmc
  gains: {k1: 65.0, k2: 10.0, k3: 100.0, Gamma1: 0.001, Gamma2: 0.02, G: 100.0, Phi: 10.0, gamma0: 7e-05, gamma1: 7e-05, gamma12: 7e-05}
  options: {motion_observer_hz: 4.0}
reference:
  kind: sine
  amplitude: 0.1        # m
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
