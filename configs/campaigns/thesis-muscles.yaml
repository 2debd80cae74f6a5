# The thesis's muscle experiments (Tables 7.2, 7.3 and 7.4) on the emulator: every row of the
# three tables is one condition, each law on its best estimator set (below), repeated with five noise
# seeds as the thesis repeated each rig test five times. Each condition names the thesis row it
# reproduces (thesis-values.yaml); the campaign refuses to load if a condition's controller,
# valves, reference, loads or frequency differ from that row's. The thesis found no PID gains
# that worked on the muscles: no PID rows.
#
# Run it:          hil campaign configs/campaigns/thesis-muscles.yaml
# CI-sized:        hil campaign configs/campaigns/thesis-muscles.yaml --duration 1 --seeds 1
#
# Best estimator set of each law, measured on the emulator (seed 1, 20 s, sine; docs/controllers.md):
# the force balance with the 1 Hz motion observer (ESO) for all three laws (B-SMC 0.48 deg against
# 0.58 deg on the thesis's regressions, SMC 0.30 deg against 0.88 deg). Every law on the thesis's
# own estimators: thesis-muscles-thesis-estimators.yaml.
#
# Paths are relative to this file. Nominal condition: 5/3-way proportional valve, 2.2 kg on the
# rig and in the controller's model, 0.1 Hz sine of 0.1 rad or the multiple-step input, 20 s.
name: thesis-muscles
description: >-
  Antagonistic muscles, thesis Tables 7.2-7.4: DAB-SMC over frequency, load and load mismatch;
  PWM valve circuits; DAB-SMC without hysteresis compensation (B-SMC) and SMC.
thesis_values: thesis-values.yaml
seeds: 5
endpoint: inproc://

conditions:
  # ---- Table 7.2: sine tracking, DAB-SMC, 5/3-way valve ----------------------------------
  - name: dabsmc-sine
    base: ../muscles-dabsmc-sine.yaml
    thesis: dabsmc-sine
  - name: dabsmc-sine-0.05hz
    base: ../muscles-dabsmc-sine.yaml
    set: {reference.frequency_hz: 0.05}
    thesis: dabsmc-sine-0.05hz
  - name: dabsmc-sine-0.2hz
    base: ../muscles-dabsmc-sine.yaml
    set: {reference.frequency_hz: 0.2}
    thesis: dabsmc-sine-0.2hz
  - name: dabsmc-sine-1.1kg
    base: ../muscles-dabsmc-sine.yaml
    set: {rig.load_mass: 1.1, controller.model.load_mass: 1.1}
    thesis: dabsmc-sine-1.1kg
  - name: dabsmc-sine-3.3kg
    base: ../muscles-dabsmc-sine.yaml
    set: {rig.load_mass: 3.3, controller.model.load_mass: 3.3}
    thesis: dabsmc-sine-3.3kg
  - name: dabsmc-sine-1.1kg-model2.2
    base: ../muscles-dabsmc-sine.yaml
    set: {rig.load_mass: 1.1, controller.model.load_mass: 2.2}
    thesis: dabsmc-sine-1.1kg-model2.2
  - name: dabsmc-sine-3.3kg-model2.2
    base: ../muscles-dabsmc-sine.yaml
    set: {rig.load_mass: 3.3, controller.model.load_mass: 2.2}
    thesis: dabsmc-sine-3.3kg-model2.2

  # ---- Table 7.3: multiple-step regulation, DAB-SMC, 5/3-way valve -----------------------
  - name: dabsmc-multistep
    base: ../muscles-dabsmc-multistep.yaml
    thesis: dabsmc-multistep
  - name: dabsmc-multistep-1.1kg
    base: ../muscles-dabsmc-multistep.yaml
    set: {rig.load_mass: 1.1, controller.model.load_mass: 1.1}
    thesis: dabsmc-multistep-1.1kg
  - name: dabsmc-multistep-3.3kg
    base: ../muscles-dabsmc-multistep.yaml
    set: {rig.load_mass: 3.3, controller.model.load_mass: 3.3}
    thesis: dabsmc-multistep-3.3kg
  - name: dabsmc-multistep-1.1kg-model2.2
    base: ../muscles-dabsmc-multistep.yaml
    set: {rig.load_mass: 1.1, controller.model.load_mass: 2.2}
    thesis: dabsmc-multistep-1.1kg-model2.2
  - name: dabsmc-multistep-3.3kg-model2.2
    base: ../muscles-dabsmc-multistep.yaml
    set: {rig.load_mass: 3.3, controller.model.load_mass: 2.2}
    thesis: dabsmc-multistep-3.3kg-model2.2

  # ---- Table 7.4: PWM valve circuits (20 Hz carrier), other control laws -----------------
  - name: dabsmc-pwm32-sine
    base: ../muscles-dabsmc-pwm32-sine.yaml
    thesis: dabsmc-pwm32-sine
  - name: dabsmc-pwm32-multistep
    base: ../muscles-dabsmc-pwm32-multistep.yaml
    thesis: dabsmc-pwm32-multistep
  - name: dabsmc-pwm22-sine
    base: ../muscles-dabsmc-pwm22-sine.yaml
    thesis: dabsmc-pwm22-sine
  - name: dabsmc-pwm22-multistep
    base: ../muscles-dabsmc-pwm22-multistep.yaml
    thesis: dabsmc-pwm22-multistep
  - name: dabsmc-nohc-sine          # "DAB-SMC without HC": B-SMC, the observers off
    base: ../muscles-bsmc-sine.yaml
    thesis: dabsmc-nohc-sine
  - name: dabsmc-nohc-multistep
    base: ../muscles-bsmc-multistep.yaml
    thesis: dabsmc-nohc-multistep
  - name: smc-sine
    base: ../muscles-smc-sine.yaml
    thesis: smc-sine
  - name: smc-multistep
    base: ../muscles-smc-multistep.yaml
    thesis: smc-multistep
