# SMC + ESO (integral sliding surface) on the muscles, 5/3 valve, 2.2 kg, 0.1 Hz sine of 0.1 rad.
# Thesis gains (Table 7.1), the same estimators as configs/muscles-dabsmc-sine.yaml (the motion
# observer's disturbance estimate stands in for the friction SMC does not model).
# Run it:   hil run configs/muscles-smc-sine.yaml --endpoint inproc://
# Campaign overrides: --set reference.frequency_hz=0.2, --set rig.load_mass=3.3 (rig and model),
#   --set rig.load_mass=3.3 --set controller.model.load_mass=2.2 (load mismatch).
name: muscles-smc-sine
description: "SMC + ESO (integral sliding surface) on the muscles, 5/3 valve, 2.2 kg, 0.1 Hz sine of 0.1 rad."
seed: 1
rig:
  actuator: muscles
  valves: "5/3"
  load_mass: 2.2        # kg; controller.model.load_mass defaults to this
controller:
  kind: smc
  gains: {lambda: 8.0, G: 30.0, Phi: 10.0}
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
