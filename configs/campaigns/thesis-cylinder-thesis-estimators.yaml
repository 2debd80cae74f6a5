# The thesis's cylinder rows (Tables 6.3-6.5) with every law on the thesis's own estimators: velocity by a
# 20-point regression of the interpolated encoder, acceleration by a 20-point regression of that
# velocity, no motion observer: the controllers exactly as the thesis ran them on its rig. Its
# companion, thesis-cylinder.yaml, gives every law its best estimator set instead (docs/controllers.md).
#
# Run it:          hil campaign configs/campaigns/thesis-cylinder-thesis-estimators.yaml --jobs 2
# CI-sized:        hil campaign configs/campaigns/thesis-cylinder-thesis-estimators.yaml --duration 1 --seeds 1
#
# Paths are relative to this file. The calibration of the emulator to the rig
# (configs/calibration/cylinder-thesis.yaml) fits its training rows (PID, SMC, B-SMC) and reports the
# DAB-SMC rows apart.
name: thesis-cylinder-thesis-estimators
description: >-
  Cylinder, thesis Tables 6.3-6.5, every law with the thesis's estimators (20-point regressions
  for velocity and acceleration, no motion observer).
thesis_values: thesis-values.yaml
seeds: 5
endpoint: inproc://

conditions:
  - name: dabsmc-sine
    base: ../cylinder-dabsmc-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine
  - name: dabsmc-sine-0.05hz
    base: ../cylinder-dabsmc-sine.yaml
    set: {reference.frequency_hz: 0.05, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-0.05hz
  - name: dabsmc-sine-0.2hz
    base: ../cylinder-dabsmc-sine.yaml
    set: {reference.frequency_hz: 0.2, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-0.2hz
  - name: dabsmc-sine-4.4kg
    base: ../cylinder-dabsmc-sine.yaml
    set: {rig.load_mass: 4.4, controller.model.load_mass: 4.4, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-4.4kg
  - name: dabsmc-sine-16kg
    base: ../cylinder-dabsmc-sine.yaml
    set: {rig.load_mass: 16.0, controller.model.load_mass: 16.0, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-16kg
  - name: dabsmc-sine-4.4kg-model9
    base: ../cylinder-dabsmc-sine.yaml
    set: {rig.load_mass: 4.4, controller.model.load_mass: 9.0, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-4.4kg-model9
  - name: dabsmc-sine-16kg-model9
    base: ../cylinder-dabsmc-sine.yaml
    set: {rig.load_mass: 16.0, controller.model.load_mass: 9.0, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-16kg-model9
  - name: dabsmc-multistep
    base: ../cylinder-dabsmc-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep
  - name: dabsmc-multistep-4.4kg
    base: ../cylinder-dabsmc-multistep.yaml
    set: {rig.load_mass: 4.4, controller.model.load_mass: 4.4, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep-4.4kg
  - name: dabsmc-multistep-16kg
    base: ../cylinder-dabsmc-multistep.yaml
    set: {rig.load_mass: 16.0, controller.model.load_mass: 16.0, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep-16kg
  - name: dabsmc-multistep-4.4kg-model9
    base: ../cylinder-dabsmc-multistep.yaml
    set: {rig.load_mass: 4.4, controller.model.load_mass: 9.0, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep-4.4kg-model9
  - name: dabsmc-multistep-16kg-model9
    base: ../cylinder-dabsmc-multistep.yaml
    set: {rig.load_mass: 16.0, controller.model.load_mass: 9.0, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep-16kg-model9
  - name: dabsmc-pwm32-sine
    base: ../cylinder-dabsmc-pwm32-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-pwm32-sine
  - name: dabsmc-pwm32-multistep
    base: ../cylinder-dabsmc-pwm32-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-pwm32-multistep
  - name: dabsmc-pwm22-sine
    base: ../cylinder-dabsmc-pwm22-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-pwm22-sine
  - name: dabsmc-pwm22-multistep
    base: ../cylinder-dabsmc-pwm22-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-pwm22-multistep
  - name: dabsmc-nofc-sine
    base: ../cylinder-bsmc-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-nofc-sine
  - name: dabsmc-nofc-multistep
    base: ../cylinder-bsmc-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-nofc-multistep
  - name: pid-sine
    base: ../cylinder-pid-sine.yaml
    thesis: pid-sine
  - name: pid-multistep
    base: ../cylinder-pid-multistep.yaml
    thesis: pid-multistep
  - name: smc-sine
    base: ../cylinder-smc-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: smc-sine
  - name: smc-multistep
    base: ../cylinder-smc-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: smc-multistep
