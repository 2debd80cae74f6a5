# The thesis's muscles rows (Tables 7.2-7.4) with every law on the thesis's own estimators: velocity by a
# 20-point regression of the interpolated encoder, acceleration by a 20-point regression of that
# velocity, no motion observer: the controllers exactly as the thesis ran them on its rig. Its
# companion, thesis-muscles.yaml, gives every law its best estimator set instead (docs/controllers.md).
#
# Run it:          hil campaign configs/campaigns/thesis-muscles-thesis-estimators.yaml --jobs 2
# CI-sized:        hil campaign configs/campaigns/thesis-muscles-thesis-estimators.yaml --duration 1 --seeds 1
#
# Paths are relative to this file. The calibration of the emulator to the rig
# (configs/calibration/muscles-thesis.yaml) fits its training rows (PID, SMC, B-SMC) and reports the
# DAB-SMC rows apart.
name: thesis-muscles-thesis-estimators
description: >-
  Muscles, thesis Tables 7.2-7.4, every law with the thesis's estimators (20-point regressions
  for velocity and acceleration, no motion observer).
thesis_values: thesis-values.yaml
seeds: 5
endpoint: inproc://

conditions:
  - name: dabsmc-sine
    base: ../muscles-dabsmc-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine
  - name: dabsmc-sine-0.05hz
    base: ../muscles-dabsmc-sine.yaml
    set: {reference.frequency_hz: 0.05, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-0.05hz
  - name: dabsmc-sine-0.2hz
    base: ../muscles-dabsmc-sine.yaml
    set: {reference.frequency_hz: 0.2, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-0.2hz
  - name: dabsmc-sine-1.1kg
    base: ../muscles-dabsmc-sine.yaml
    set: {rig.load_mass: 1.1, controller.model.load_mass: 1.1, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-1.1kg
  - name: dabsmc-sine-3.3kg
    base: ../muscles-dabsmc-sine.yaml
    set: {rig.load_mass: 3.3, controller.model.load_mass: 3.3, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-3.3kg
  - name: dabsmc-sine-1.1kg-model2.2
    base: ../muscles-dabsmc-sine.yaml
    set: {rig.load_mass: 1.1, controller.model.load_mass: 2.2, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-1.1kg-model2.2
  - name: dabsmc-sine-3.3kg-model2.2
    base: ../muscles-dabsmc-sine.yaml
    set: {rig.load_mass: 3.3, controller.model.load_mass: 2.2, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-sine-3.3kg-model2.2
  - name: dabsmc-multistep
    base: ../muscles-dabsmc-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep
  - name: dabsmc-multistep-1.1kg
    base: ../muscles-dabsmc-multistep.yaml
    set: {rig.load_mass: 1.1, controller.model.load_mass: 1.1, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep-1.1kg
  - name: dabsmc-multistep-3.3kg
    base: ../muscles-dabsmc-multistep.yaml
    set: {rig.load_mass: 3.3, controller.model.load_mass: 3.3, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep-3.3kg
  - name: dabsmc-multistep-1.1kg-model2.2
    base: ../muscles-dabsmc-multistep.yaml
    set: {rig.load_mass: 1.1, controller.model.load_mass: 2.2, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep-1.1kg-model2.2
  - name: dabsmc-multistep-3.3kg-model2.2
    base: ../muscles-dabsmc-multistep.yaml
    set: {rig.load_mass: 3.3, controller.model.load_mass: 2.2, controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-multistep-3.3kg-model2.2
  - name: dabsmc-pwm32-sine
    base: ../muscles-dabsmc-pwm32-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-pwm32-sine
  - name: dabsmc-pwm32-multistep
    base: ../muscles-dabsmc-pwm32-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-pwm32-multistep
  - name: dabsmc-pwm22-sine
    base: ../muscles-dabsmc-pwm22-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-pwm22-sine
  - name: dabsmc-pwm22-multistep
    base: ../muscles-dabsmc-pwm22-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-pwm22-multistep
  - name: dabsmc-nohc-sine
    base: ../muscles-bsmc-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-nohc-sine
  - name: dabsmc-nohc-multistep
    base: ../muscles-bsmc-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: dabsmc-nohc-multistep
  - name: smc-sine
    base: ../muscles-smc-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: smc-sine
  - name: smc-multistep
    base: ../muscles-smc-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: smc-multistep
