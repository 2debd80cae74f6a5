# The cylinder rig calibrated to the thesis's PID, SMC and B-SMC rows (Table 6.5, every law on the thesis's
# estimators), made by: hil calibrate configs/calibration/cylinder-thesis.yaml --trials 40 --jobs 2
# The emulator's plant takes `identified:`; the controllers' nominal model keeps the nominal values.
# Training rows, geometric mean of emulated/thesis 1.08 (nominal rig 1.40). The held-out DAB-SMC rows
# (thesis estimators) get worse: 8.66 against 3.69, with more runs stopped at the limits (docs/calibration.md).
# Use it: --set rig.file=configs/rigs/cylinder-calibrated.yaml
name: festo-cylinder-calibrated
actuator: cylinder
valves: 5/3
load_mass: 9.0
p0: 350000.0
plant: {}
board:
  rate_hz: 1000
  watchdog_s: 0.1
  analog_in:
  - name: chamber1/pressure_v
    signal: p1
    range_v:
    - 0
    - 10
    bits: 16
    gain_v_per_pa: 1.0e-05
    offset_v: 0.0
    zero_pa: 1.0e5
    noise_v: 0.002
  - name: chamber2/pressure_v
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
  - -0.145
  - 0.145
  pressure_max_pa: 800000.0
  pressure_min_pa: 0.0
  command_v: 5.0
identified:
  friction:
    F_c: 28.171880894082683
    F_s: 76.20753106295987
    sigma_2: 88.92788674887777
  valve:
    dead_time: 0.0033625088858844597
  gas:
    line_resistance: 19452839.57020777
  sensors:
    pressure_delay: 0.0009324319394657856
  beam:
    load_mass_basis: external
