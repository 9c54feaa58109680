"""The numbers of IRIS's low-level control stack, each with its source. One place; everything else imports them.

Gains: the reference hardware node sends rotor-side kp = 8, 8, 8, 6, 6, 6 and kd = 0.03, 0.15, 0.06, 0.05, 0.03, 0.03
(iris_facts.md §3). A gain on the rotor becomes gain · r² at the output shaft (r = 6.33, go_m8010_protocol.md §5:
kp_o = 40.07 · kp_r), so the output-side defaults below are those values times 6.33².
"""

GEAR_RATIO = 6.33  # GO-M8010-6 planetary, queryGearRatio(GO_M8010_6) (go_m8010_protocol.md §5)
PEAK_TORQUE_NM = 23.7  # GO-M8010-6 peak output torque (iris_facts.md §3)

ROTOR_KP = (8.0, 8.0, 8.0, 6.0, 6.0, 6.0)  # reference node, rotor side, N·m/rad
ROTOR_KD = (0.03, 0.15, 0.06, 0.05, 0.03, 0.03)  # reference node, rotor side, N·m·s/rad
KP = tuple(round(k * GEAR_RATIO**2, 4) for k in ROTOR_KP)  # output side: 320.5512, …, 240.4134
KD = tuple(round(k * GEAR_RATIO**2, 4) for k in ROTOR_KD)  # output side: 1.2021, 6.0103, …

CONTROL_RATE_HZ = 200.0  # reference node loop and the paper
LOWPASS_ALPHA = 0.08  # f <- (1 - alpha) f + alpha q_des per tick (paper: "α = 0.08")
# Velocity ramp limits per motor (output side, rad/s): the paper's "velocity-limited ramping 0.6-1.0 rad/s".
VELOCITY_LIMITS = (0.6, 0.6, 0.6, 0.8, 1.0, 1.0)

HOLD_AFTER_S = 0.25  # no command for this long -> HOLD (paper: "a 250 ms command timeout")
PASSIVE_AFTER_S = 5.0  # no command for this long -> PASSIVE (zero torque)

# Damping-only safe state (kp = 0) after a fault and while releasing on disconnect, output side, N·m·s/rad per motor.
# Sized so that the arm sinks under gravity at under ~1 rad/s instead of dropping: joint2 carries up to ~17 N·m of
# gravity torque with the arm horizontal, joint3 ~7 N·m; the wrist motors carry little. Kept below kd·dt/I ≈ 1 for the
# lightest (wrist) motors so a 1 kHz explicit loop (the emulator) stays stable.
SAFE_DAMPING = (20.0, 20.0, 10.0, 2.0, 2.0, 2.0)

MAX_TEMPERATURE_C = 80.0  # our safe-state threshold, below the motor's own 90 °C over-temperature trip
