# SMC + ESO (integral sliding surface) on the cylinder, 5/3 valve, 9 kg, 0.1 Hz sine of 0.1 m.
# Thesis gains (Table 6.1), the same estimators as configs/cylinder-dabsmc-sine.yaml (the motion
# observer's disturbance estimate stands in for the friction SMC does not model).
# Run it:   hil run configs/cylinder-smc-sine.yaml --endpoint inproc://
# Campaign overrides: --set reference.frequency_hz=0.2, --set rig.load_mass=16 (rig and model),
#   --set rig.load_mass=16 --set controller.model.load_mass=9 (load mismatch).
name: cylinder-smc-sine
description: "SMC + ESO (integral sliding surface) on the cylinder, 5/3 valve, 9 kg, 0.1 Hz sine of 0.1 m."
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
