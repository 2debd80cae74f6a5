# The thesis's cylinder experiments (Tables 6.3, 6.4 and 6.5) on the emulator: every row of the
# three tables is one condition, each law on its best estimator set (below), repeated with five noise
# seeds as the thesis repeated each rig test five times. Each condition names the thesis row it
# reproduces (thesis-values.yaml); the campaign refuses to load if a condition's controller,
# valves, reference, loads or frequency differ from that row's.
#
# Run it:          hil campaign configs/campaigns/thesis-cylinder.yaml
# CI-sized:        hil campaign configs/campaigns/thesis-cylinder.yaml --duration 1 --seeds 1
# Part of it:      hil campaign configs/campaigns/thesis-cylinder.yaml --only 'pid-*' --only 'smc-*'
#
# Best estimator set of each law, measured on the emulator (seed 1, 20 s, sine; docs/controllers.md):
# DAB-SMC and B-SMC the force balance with the 4 Hz motion observer (ESO; B-SMC 3.48 mm against
# 5.13 mm on the thesis's regressions), SMC the thesis's 20-point regressions (1.31 mm against 2.03 mm
# with the ESO), PID a 5-point velocity regression (7.2 mm against 20 mm with 20 points). Every law on
# the thesis's own estimators: thesis-cylinder-thesis-estimators.yaml.
#
# Paths are relative to this file. Nominal condition: 5/3-way proportional valve, 9 kg on the
# rig and in the controller's model, 0.1 Hz sine of 0.1 m or the multiple-step input, 20 s.
name: thesis-cylinder
description: >-
  Cylinder, thesis Tables 6.3-6.5: DAB-SMC over frequency, load and load mismatch; PWM valve
  circuits; DAB-SMC without friction compensation (B-SMC), PID and SMC.
thesis_values: thesis-values.yaml
seeds: 5
endpoint: inproc://

conditions:
  # ---- Table 6.3: sine tracking, DAB-SMC, 5/3-way valve ----------------------------------
  - name: dabsmc-sine
    base: ../cylinder-dabsmc-sine.yaml
    thesis: dabsmc-sine
  - name: dabsmc-sine-0.05hz
    base: ../cylinder-dabsmc-sine.yaml
    set: {reference.frequency_hz: 0.05}
    thesis: dabsmc-sine-0.05hz
  - name: dabsmc-sine-0.2hz
    base: ../cylinder-dabsmc-sine.yaml
    set: {reference.frequency_hz: 0.2}
    thesis: dabsmc-sine-0.2hz
  - name: dabsmc-sine-4.4kg
    base: ../cylinder-dabsmc-sine.yaml
    set: {rig.load_mass: 4.4, controller.model.load_mass: 4.4}
    thesis: dabsmc-sine-4.4kg
  - name: dabsmc-sine-16kg
    base: ../cylinder-dabsmc-sine.yaml
    set: {rig.load_mass: 16.0, controller.model.load_mass: 16.0}
    thesis: dabsmc-sine-16kg
  - name: dabsmc-sine-4.4kg-model9
    base: ../cylinder-dabsmc-sine.yaml
    set: {rig.load_mass: 4.4, controller.model.load_mass: 9.0}
    thesis: dabsmc-sine-4.4kg-model9
  - name: dabsmc-sine-16kg-model9
    base: ../cylinder-dabsmc-sine.yaml
    set: {rig.load_mass: 16.0, controller.model.load_mass: 9.0}
    thesis: dabsmc-sine-16kg-model9

  # ---- Table 6.4: multiple-step regulation, DAB-SMC, 5/3-way valve -----------------------
  - name: dabsmc-multistep
    base: ../cylinder-dabsmc-multistep.yaml
    thesis: dabsmc-multistep
  - name: dabsmc-multistep-4.4kg
    base: ../cylinder-dabsmc-multistep.yaml
    set: {rig.load_mass: 4.4, controller.model.load_mass: 4.4}
    thesis: dabsmc-multistep-4.4kg
  - name: dabsmc-multistep-16kg
    base: ../cylinder-dabsmc-multistep.yaml
    set: {rig.load_mass: 16.0, controller.model.load_mass: 16.0}
    thesis: dabsmc-multistep-16kg
  - name: dabsmc-multistep-4.4kg-model9
    base: ../cylinder-dabsmc-multistep.yaml
    set: {rig.load_mass: 4.4, controller.model.load_mass: 9.0}
    thesis: dabsmc-multistep-4.4kg-model9
  - name: dabsmc-multistep-16kg-model9
    base: ../cylinder-dabsmc-multistep.yaml
    set: {rig.load_mass: 16.0, controller.model.load_mass: 9.0}
    thesis: dabsmc-multistep-16kg-model9

  # ---- Table 6.5: PWM valve circuits (20 Hz carrier), other control laws -----------------
  - name: dabsmc-pwm32-sine
    base: ../cylinder-dabsmc-pwm32-sine.yaml
    thesis: dabsmc-pwm32-sine
  - name: dabsmc-pwm32-multistep
    base: ../cylinder-dabsmc-pwm32-multistep.yaml
    thesis: dabsmc-pwm32-multistep
  - name: dabsmc-pwm22-sine
    base: ../cylinder-dabsmc-pwm22-sine.yaml
    thesis: dabsmc-pwm22-sine
  - name: dabsmc-pwm22-multistep
    base: ../cylinder-dabsmc-pwm22-multistep.yaml
    thesis: dabsmc-pwm22-multistep
  - name: dabsmc-nofc-sine          # "DAB-SMC without FC": B-SMC, the observer off
    base: ../cylinder-bsmc-sine.yaml
    thesis: dabsmc-nofc-sine
  - name: dabsmc-nofc-multistep
    base: ../cylinder-bsmc-multistep.yaml
    thesis: dabsmc-nofc-multistep
  - name: pid-sine
    base: ../cylinder-pid-sine.yaml
    set: {estimator.velocity.n: 5}
    thesis: pid-sine
  - name: pid-multistep
    base: ../cylinder-pid-multistep.yaml
    set: {estimator.velocity.n: 5}
    thesis: pid-multistep
  - name: smc-sine
    base: ../cylinder-smc-sine.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: smc-sine
  - name: smc-multistep
    base: ../cylinder-smc-multistep.yaml
    set: {controller.options.motion_observer_hz: null, estimator.acceleration.kind: regression}
    thesis: smc-multistep
