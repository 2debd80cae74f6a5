# DAB-SMC (thesis estimators) on the cylinder exactly as in the thesis: Table 6.1 gains, 20-point regressions for velocity and acceleration.
# On the emulator this chatters at the command limits (docs/controllers.md); the same gains with
# the emulator's estimators: configs/cylinder-dabsmc-multistep.yaml.
# Run it:   hil run configs/cylinder-dabsmc-thesis-multistep.yaml --endpoint inproc://
# Campaign overrides: --set rig.load_mass=16 (rig and model),
#   --set rig.load_mass=16 --set controller.model.load_mass=9 (load mismatch).
name: cylinder-dabsmc-thesis-multistep
description: "DAB-SMC (thesis estimators) on the cylinder exactly as in the thesis: Table 6.1 gains, 20-point regressions for velocity and acceleration."
seed: 1
rig:
  actuator: cylinder
  valves: "5/3"
  load_mass: 9.0        # kg; controller.model.load_mass defaults to this
controller:
  kind: dabsmc
  gains: {k1: 65.0, k2: 10.0, k3: 100.0, Gamma1: 0.001, Gamma2: 0.02, G: 100.0, Phi: 10.0, gamma0: 7e-05, gamma1: 7e-05, gamma12: 7e-05}
reference:
  kind: multistep
  amplitude: 0.1        # m, first level; then 0.05, 0.025, 0.0125, 0
estimator:
  interpolate_encoder: true
  velocity: {kind: regression, n: 20}
  acceleration: {kind: regression, n: 20}
loop:
  rate_hz: 1000
  duration_s: 20
driver:
  endpoint: spawn://         # a rigsim process for the run; inproc://, tcp://HOST:PORT or a serial device also work
  mode: lockstep
