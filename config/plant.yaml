# Parameters of the coupled land-air plant (landair_model.params.PlantParams).
# Identical to the built-in defaults (a test checks it). SI units; per-corner lists FL, FR, RL, RR.
# "paper Table I" = number from the paper's Table I / text; "estimate" = our reasoned estimate.
plant:
  ros__parameters:
    gravity: 9.81                    # estimate: standard gravity, rounded
    body:
      total_mass: 20.62              # paper Table I: battery 5.74 + flight module 7.81 + chassis 7.07 kg
      length: 0.70                   # estimate: body footprint length = folded span 700 mm (paper) with folded arms inside it
      width: 0.47                    # estimate: footprint width so that the folded outline 0.70 x 0.47 is 79 % smaller than 1.25 x 1.25
      height: 0.25                   # estimate: body cuboid height for the inertia; whole robot 552 mm tall (paper) incl. wheels
      flight_electronics_mass: 3.0   # estimate: flight module 7.81 kg (paper) minus 4 x (arm 0.35 + tip 0.85) kg
      core_com_z: -0.06              # estimate: chassis + battery (9.8 kg) 6 cm below the cuboid centre, battery tray on the chassis floor
    arms:
      span_unfolded: 1.25            # paper Table I: 1250 mm length and width, X with 45 deg half angle
      pivot_x: 0.22                  # estimate: pivots inside the footprint so the folded tips stay inside it
      pivot_y: 0.235                 # estimate: pivots at the body side (half the footprint width)
      pivot_z: 0.10                  # estimate: arms mounted 0.10 m above the body cuboid centre
      folded_tilt_front_deg: 20.0    # paper: folded front arms tilt 20 deg up (staggered folding)
      folded_tilt_rear_deg: 0.0      # paper: folded rear arms stay horizontal
      arm_mass: 0.35                 # estimate: carbon tube + fold joint per arm
      tip_mass: 0.85                 # estimate: KV170 motor ~0.55 kg + 26-inch prop ~0.1 kg + mount/ESC
      section_width: 0.04            # estimate: arm tube cross-section
      section_height: 0.04           # estimate: arm tube cross-section
    rotors:
      radius: 0.330                  # paper Table I: 26-inch propellers
      c_T: 5.124e-4                  # estimate: hover 50.57 N per rotor at 3000 rpm (314.16 rad/s) -> 50.57 / 314.16^2
      c_Q: 1.95e-5                   # estimate: Q/T = 0.038 m (1.9 N m at hover, typical 26-inch prop data); 3.9 N m at max < 5 N m motor
      max_speed: 450.0               # estimate: Omega_max 4300 rpm -> thrust-to-weight 2.05
      motor_time_constant: 0.06      # estimate: large low-KV motor with a 26-inch prop
      rotor_inertia: 2.5e-3          # estimate: prop 0.06 kg as a 0.66 m rod (2.2e-3) + motor bell
      spin_direction: [-1.0, 1.0, 1.0, -1.0]   # estimate: +1 = CCW seen from above; PX4 quad-X pattern (FR, RL CCW)
      ground_effect_z_min: 0.15      # estimate: clamp of the ground-effect height, R/2.2 > R/4, below any hub height on wheels
      motor_torque_max: 5.0          # paper Table I: flight motor max torque 5 N m
    chassis:
      wheel_x_front: 0.28            # estimate: strut attachment x (chassis frame), wheelbase 0.56 m
      wheel_x_rear: -0.28            # estimate: symmetric, so the unfolded CoM is centred between the rotors (hover trim)
      wheel_y: 0.20                  # estimate: half track 0.20 m (track 0.40 m inside the 0.47 m body)
      wheel_attach_z: -0.05          # estimate: strut top 0.05 m below the body cuboid centre
      wheel_radius: 0.10             # estimate: 200 mm wheels (15.1 m/s -> 151 rad/s)
      wheel_inertia: 4.0e-3          # estimate: 0.6 kg wheel ~0.5 m r^2 = 3e-3 plus drivetrain
      max_steering_angle: 0.5        # estimate: 29 deg bicycle angle
      steering_rate: 6.0             # estimate: RC steering servo ~0.17 s / 60 deg
      drive_torque_max: 12.0         # paper Table I: 12 N m drive motor (taken as rear-axle torque)
      drive_no_load_speed: 160.0     # estimate: wheel speed where the drive torque fades to 0 (16 m/s > 15.10 m/s max, paper)
      wheel_speed_kp: 2.0            # estimate: wheel-speed loop P gain
      wheel_speed_ki: 8.0            # estimate: wheel-speed loop I gain
      brake_torque_max: 8.0          # estimate: per wheel; 4 wheels hold the robot on 35 deg (needs 11.6 N m total)
      rolling_resistance: 0.015      # estimate: rubber tire on asphalt
      rolling_speed_eps: 0.05        # estimate: regularisation speed of the rolling-resistance sign
    tires:
      B_x: 11.0                      # estimate: magic-formula stiffness factor, longitudinal
      C_x: 1.65                      # estimate: shape factor, longitudinal (Pacejka's typical value)
      E_x: 0.1                       # estimate: curvature factor, longitudinal
      B_y: 9.0                       # estimate: stiffness factor, lateral (per rad)
      C_y: 1.35                      # estimate: shape factor, lateral
      E_y: 0.2                       # estimate: curvature factor, lateral
      relaxation_length_x: 0.05      # estimate: half the wheel radius
      relaxation_length_y: 0.10      # estimate: about the wheel radius
      max_slip_ratio: 1.0            # estimate: bristle deflection limit, slip ratio of a locked wheel
      max_slip_angle: 1.2            # estimate: bristle deflection limit, rad
      low_speed_damping_x: 200.0     # estimate: damps the standstill tire spring (N s/m per wheel)
      low_speed_damping_y: 300.0     # estimate: damps the standstill tire spring (N s/m per wheel)
      low_speed: 1.0                 # estimate: speed below which the low-speed damping fades in
      # Kept after the re-derivation (issue 18): 200 mm RC tires with foam inserts deflect ~3 %
      # of their radius under the 43 + 7 N corner load (3.4 mm at 15 kN/m); the wheel-hop mode
      # sqrt((k_tire + k_susp) / m_u) / 2 pi = 25 Hz stays 5x above the sprung one, so the
      # quarter-car modes stay separate.
      vertical_stiffness: 15000.0    # estimate: ~3.4 mm tire deflection under 50 N
      # zeta_tire = 50 / (2 sqrt(15000 x 0.75)) = 0.24: rubber with foam damps more than a
      # pneumatic car tire (0.05-0.1); the strut damper does the work.
      vertical_damping: 50.0         # estimate: light tire damping
    suspension:
      # Re-derived (issue 18) for a landing strut, not a road car's ride spring. Sprung mass per
      # corner m_c = (20.62 - 4 x 0.75) / 4 = 4.4 kg, 43.2 N static on the flat. A strut hangs at
      # full extension in flight and a touchdown only compresses it, so little droop travel is
      # needed: static sag ~1/8 of the 80 mm travel (10 mm) leaves ~70 mm for the touchdown.
      # k = 43.2 N / 0.010 m ~ 4300 N/m: sprung frequency sqrt(k / m_c) / 2 pi = 5.0 Hz. Checks:
      # a 1 m/s sink stops within sag + v sqrt(m_c / k) = 10 + 32 mm < 80 mm even undamped; on
      # 30 deg the load transfer (2 m g sin(30) h / L = 100 N between the axles, CoM h = 0.276 m,
      # wheelbase L = 0.56 m) tilts the body atan(50 N / (k_series L)) ~ 1.5 deg past the slope
      # (3.7 deg with the former 1500 N/m). Nothing here was fitted to a landing metric.
      stiffness: 4300.0              # estimate: 10 mm static sag per corner, 5.0 Hz sprung mode
      # c = 2 zeta sqrt(k m_c) with zeta = 0.65 (a well-damped strut settles in about one period
      # without overshooting twice; landing gear and performance dampers sit at 0.5-0.7):
      # 2 x 0.65 x sqrt(4300 x 4.4) = 179 N s/m.
      damping: 180.0                 # estimate: 0.65 of critical for the sprung corner mass
      stroke_max: 0.08               # estimate: MacPherson strut travel of a large RC chassis
      strut_length: 0.20             # estimate: attachment point to wheel centre at full extension
      unsprung_mass: 0.75            # estimate: wheel + tire + upright per corner
      stop_stiffness: 50000.0        # estimate: rubber bump/rebound stops
      stop_damping: 200.0            # estimate: bump/rebound stop damping
    servos:
      torque_max: 8.0                # paper Table I: 8 N m arm servos ("steering gear")
      rate_max: 1.5                  # estimate: 135 deg fold in ~1.6 s
      position_gain: 10.0            # estimate: servo position loop (rate demand per rad of error)
      velocity_gain: 20.0            # estimate: servo velocity loop, about 65 rad/s with the arm inertia
      joint_damping: 0.05            # estimate: joint friction
      stop_stiffness: 2000.0         # estimate: mechanical end stops of fold and tilt
      stop_damping: 20.0             # estimate: end-stop damping
      tilt_min: -0.05                # estimate: tilt end stop below horizontal
      tilt_max: 0.60                 # estimate: tilt end stop above (an unlocked arm pushed by thrust ends here)
      lock_tolerance: 0.05           # estimate: pin chamfer catches the arm within 0.05 rad of the lock angle
      pin_stroke_time: 0.30          # estimate: full lock-pin stroke
      pin_block_travel: 0.20         # estimate: travel at which the pin tip meets the arm's lock hole
    aero:
      air_density: 1.225             # estimate: ISA sea level
      linear_drag_xy: 1.0            # estimate: linear translational damping in body x, y
      linear_drag_z: 2.0             # estimate: linear translational damping in body z (rotor inflow)
      rotational_damping: 0.5        # estimate: linear rotational damping, all axes
      drag_coefficient: 0.9          # estimate: bluff body c_w
      frontal_area: 0.26             # estimate: 0.552 m height x 0.47 m width
    contact:
      stiffness: 100000.0            # estimate: body/hub penalty spring per point, 0.5 mm under a quarter of the weight, 200 rad/s at the smallest effective point mass (2.5 kg)
      damping: 1000.0                # estimate: ~0.7 of critical for the body on four corners, 0.4 of the explicit limit at the smallest effective point mass
      friction_factor: 0.8           # estimate: body shell / motor bell on ground slides easier than rubber (times the terrain friction)
      friction_speed: 0.01           # estimate: regularization speed of the Coulomb friction (raised per point for explicit stability, see plant.py)
