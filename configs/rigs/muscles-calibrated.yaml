# The muscle rig calibrated to the thesis's SMC and B-SMC rows (Table 7.4, every law on the thesis's
# estimators), made by: hil calibrate configs/calibration/muscles-thesis.yaml --trials 40 --jobs 2
# The emulator's plant takes `identified:`; the controllers' nominal model keeps the nominal values.
# The fit barely improves on the nominal rig (training loss 2.71 -> 2.56; geometric mean of emulated/thesis
# on the training rows 3.32 against 3.26, on the held-out DAB-SMC rows 7.94 against 7.29; docs/calibration.md).
# Use it: --set rig.file=configs/rigs/muscles-calibrated.yaml
name: festo-muscles-calibrated
actuator: muscles
valves: 5/3
load_mass: 2.2
p0: 350000.0
plant: {}
board:
  rate_hz: 1000
  watchdog_s: 0.1
  analog_in:
  - name: muscle1/pressure_v
    signal: p1
    range_v:
    - 0
    - 10
    bits: 16
    gain_v_per_pa: 1.0e-05
    offset_v: 0.0
    zero_pa: 1.0e5
    noise_v: 0.002
  - name: muscle2/pressure_v
    signal: p2
    range_v:
    - 0
    - 10
    bits: 16
    gain_v_per_pa: 1.0e-05
    offset_v: 0.0
    zero_pa: 1.0e5
    noise_v: 0.002
  circuits:
    5/3:
      outputs:
      - name: valve1/command_v
        range_v:
        - 0
        - 10
        bits: 16
        neutral_v: 5.0
    3/2:
      outputs:
      - name: valve1/command_v
        range_v:
        - 0
        - 10
        bits: 16
        neutral_v: 5.0
      - name: valve2/command_v
        range_v:
        - 0
        - 10
        bits: 16
        neutral_v: 5.0
    2/2:
      outputs:
      - name: valve1/command_v
        range_v:
        - 0
        - 10
        bits: 16
        neutral_v: 0.0
      - name: valve2/command_v
        range_v:
        - 0
        - 10
        bits: 16
        neutral_v: 0.0
      - name: valve3/command_v
        range_v:
        - 0
        - 10
        bits: 16
        neutral_v: 0.0
      - name: valve4/command_v
        range_v:
        - 0
        - 10
        bits: 16
        neutral_v: 0.0
  encoder:
    name: encoder
    counts_per_rev: 1200
    timer_hz: 1.0e6
limits:
  position:
  - -0.19
  - 0.19
  pressure_max_pa: 800000.0
  pressure_min_pa: 0.0
  command_v: 5.0
identified:
  friction:
    F_c: 47.30744935988418
    F_s: 63.87938736395001
    sigma_2: 3.755294122942658
  valve:
    dead_time: 0.0015163716849774184
  gas:
    line_resistance: 919774.6085906246
  sensors:
    pressure_delay: 0.002502399767968545
  muscles:
    torque_arms: energy
