# SMC + ESO (integral sliding surface) on the cylinder, 5/3 valve, 9 kg, multiple-step input.
# Thesis gains (Table 6.1), the same estimators as configs/cylinder-dabsmc-multistep.yaml (the motion
# observer's disturbance estimate stands in for the friction SMC does not model).
# Run it:   hil run configs/cylinder-smc-multistep.yaml --endpoint inproc://
# Campaign overrides: --set rig.load_mass=16 (rig and model),
#   --set rig.load_mass=16 --set controller.model.load_mass=9 (load mismatch).
name: cylinder-smc-multistep
description: "SMC + ESO (integral sliding surface) on the cylinder, 5/3 valve, 9 kg, multiple-step input."
seed: 1
rig:
  actuator: cylinder
  valves: "5/3"
  load_mass: 9.0        # kg; controller.model.load_mass defaults to this
controller:
  kind: smc
  gains: {lambda: 10.0, G: 100.0, Phi: 10.0}
  options: {motion_observer_hz: 4.0}
reference:
  kind: multistep
  amplitude: 0.1        # m, first level; then 0.05, 0.025, 0.0125, 0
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
