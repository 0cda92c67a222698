/* A motionbase platform's parameter vector, for libmb (docs/c-interface.md).
 * Written by motionbase export c-params from preset realistic. Do not edit: write it again.
 *
 *   #include "mb_params.h"   (after mb_runtime.h, or alone: it includes mb_layout.h)
 *   mb_loop_init(&loop, mb_params, MB_CONTROLLER_OPERATIONAL, 1, MB_STATUS_FAULTS, l, ld, NULL, 0);
 *
 * SI units, angles in radians, matrices row by row, in the order of mb_layout.h's
 * mb_param_layout. Against a layout other than the one it was written for, it does not compile. */
#ifndef MB_PARAMS_H
#define MB_PARAMS_H

#include "mb_layout.h"

#define MB_PARAMS_HEADER_HASH 0xa8f39656UL
#if !defined(MB_PARAMS_HASH) || MB_PARAMS_HASH != MB_PARAMS_HEADER_HASH || MB_N_PARAMS != 81
#error "mb_params.h was written for another parameter layout than this mb_layout.h: write it again (motionbase export c-params)"
#endif

static const double mb_params[] = {
    9.81,                 /* [0] MB_P_GRAVITY: gravity, m/s^2 */
    4000.0,               /* [1] MB_P_PAYLOAD_MASS: payload.mass, kg */
    2947.0,               /* [2] MB_P_PAYLOAD_INERTIA: payload.inertia[0][0], kg m^2 */
    0.0,                  /* [3] payload.inertia[0][1], kg m^2 */
    0.0,                  /* [4] payload.inertia[0][2], kg m^2 */
    0.0,                  /* [5] payload.inertia[1][0], kg m^2 */
    5667.0,               /* [6] payload.inertia[1][1], kg m^2 */
    0.0,                  /* [7] payload.inertia[1][2], kg m^2 */
    0.0,                  /* [8] payload.inertia[2][0], kg m^2 */
    0.0,                  /* [9] payload.inertia[2][1], kg m^2 */
    7947.0,               /* [10] payload.inertia[2][2], kg m^2 */
    0.0,                  /* [11] MB_P_PAYLOAD_COM_OFFSET: payload.com_offset[0], m */
    0.0,                  /* [12] payload.com_offset[1], m */
    -0.61,                /* [13] payload.com_offset[2], m */
    -0.66,                /* [14] MB_P_GEOMETRY_PLATFORM_JOINTS: geometry.platform_joints[0][0], m */
    -0.74,                /* [15] geometry.platform_joints[0][1], m */
    0.61,                 /* [16] geometry.platform_joints[0][2], m */
    -0.66,                /* [17] geometry.platform_joints[1][0], m */
    0.74,                 /* [18] geometry.platform_joints[1][1], m */
    0.61,                 /* [19] geometry.platform_joints[1][2], m */
    1.32,                 /* [20] geometry.platform_joints[2][0], m */
    0.0,                  /* [21] geometry.platform_joints[2][1], m */
    0.61,                 /* [22] geometry.platform_joints[2][2], m */
    -0.66,                /* [23] MB_P_GEOMETRY_BASE_JOINTS: geometry.base_joints[0][0], m */
    -0.74,                /* [24] geometry.base_joints[0][1], m */
    2.81,                 /* [25] geometry.base_joints[0][2], m */
    -0.66,                /* [26] geometry.base_joints[1][0], m */
    0.74,                 /* [27] geometry.base_joints[1][1], m */
    2.81,                 /* [28] geometry.base_joints[1][2], m */
    1.32,                 /* [29] geometry.base_joints[2][0], m */
    0.0,                  /* [30] geometry.base_joints[2][1], m */
    2.81,                 /* [31] geometry.base_joints[2][2], m */
    1.6,                  /* [32] MB_P_GEOMETRY_LEG_LENGTH_MIN: geometry.leg_length_min, m */
    3.0,                  /* [33] MB_P_GEOMETRY_LEG_LENGTH_MAX: geometry.leg_length_max, m */
    185.0,                /* [34] MB_P_SYNCHRONIZER_INERTIA_MASS: synchronizer.inertia_mass, kg */
    116.0,                /* [35] MB_P_SYNCHRONIZER_GRAVITY_MASS: synchronizer.gravity_mass, kg */
    4000.0,               /* [36] MB_P_PNEUMATIC_FORCE: pneumatic.force, N */
    920.0,                /* [37] MB_P_PNEUMATIC_DAMPING: pneumatic.damping, N s/m */
    400.0,                /* [38] MB_P_PNEUMATIC_COULOMB: pneumatic.coulomb, N */
    0.001,                /* [39] MB_P_PNEUMATIC_COULOMB_SMOOTHING: pneumatic.coulomb_smoothing, m/s */
    400.0,                /* [40] MB_P_LEGS_VISCOUS: legs.viscous, N s/m */
    150.0,                /* [41] MB_P_LEGS_COULOMB: legs.coulomb, N */
    0.001,                /* [42] MB_P_LEGS_COULOMB_SMOOTHING: legs.coulomb_smoothing, m/s */
    104.0,                /* [43] MB_P_LEGS_CYLINDER_MASS: legs.cylinder_mass, kg */
    69.33,                /* [44] MB_P_LEGS_ROD_MASS: legs.rod_mass, kg */
    0.7,                  /* [45] MB_P_LEGS_CYLINDER_COM: legs.cylinder_com, m */
    0.75,                 /* [46] MB_P_LEGS_ROD_COM: legs.rod_com, m */
    22.2,                 /* [47] MB_P_LEGS_CYLINDER_INERTIA: legs.cylinder_inertia, kg m^2 */
    13.0,                 /* [48] MB_P_LEGS_ROD_INERTIA: legs.rod_inertia, kg m^2 */
    0.668,                /* [49] MB_P_MOTOR_TORQUE_CONSTANT: motor.torque_constant, N m/A */
    0.51,                 /* [50] MB_P_MOTOR_RESISTANCE: motor.resistance, ohm */
    0.0003,               /* [51] MB_P_MOTOR_INDUCTANCE: motor.inductance, H */
    0.6685,               /* [52] MB_P_MOTOR_BACK_EMF: motor.back_emf, V s/rad */
    0.0085,               /* [53] MB_P_MOTOR_ROTOR_INERTIA: motor.rotor_inertia, kg m^2 */
    0.00105,              /* [54] MB_P_MOTOR_VISCOUS: motor.viscous, N m s/rad */
    1256.6370614359173,   /* [55] MB_P_MOTOR_SCREW_RATIO: motor.screw_ratio, rad/m */
    58.0,                 /* [56] MB_P_CONTROL_NATURAL_FREQUENCY: control.natural_frequency, rad/s */
    1.0,                  /* [57] MB_P_CONTROL_DAMPING_RATIO: control.damping_ratio, - */
    100.0,                /* [58] MB_P_CONTROL_FILTER_HZ: control.filter_hz, Hz */
    10000.0,              /* [59] MB_P_CONTROL_RATE_HZ: control.rate_hz, Hz */
    750.0,                /* [60] MB_P_LIMITS_VOLTAGE: limits.voltage, V */
    150.0,                /* [61] MB_P_LIMITS_CURRENT: limits.current, A */
    -0.22,                /* [62] MB_P_WORKSPACE_HEAVE: workspace.heave[0] (low), m */
    0.22,                 /* [63] workspace.heave[1] (high), m */
    -0.3839724354387525,  /* [64] MB_P_WORKSPACE_ROLL: workspace.roll[0] (low), rad */
    0.3839724354387525,   /* [65] workspace.roll[1] (high), rad */
    -0.29670597283903605, /* [66] MB_P_WORKSPACE_PITCH: workspace.pitch[0] (low), rad */
    0.29670597283903605,  /* [67] workspace.pitch[1] (high), rad */
    0.3,                  /* [68] MB_P_SAFETY_VELOCITY: safety.velocity[0] (z), m/s */
    0.8,                  /* [69] safety.velocity[1] (phi), rad/s */
    0.6,                  /* [70] safety.velocity[2] (theta), rad/s */
    2.5,                  /* [71] MB_P_SAFETY_ACCELERATION: safety.acceleration[0] (z), m/s^2 */
    3.0,                  /* [72] safety.acceleration[1] (phi), rad/s^2 */
    3.0,                  /* [73] safety.acceleration[2] (theta), rad/s^2 */
    25.0,                 /* [74] MB_P_SAFETY_JERK: safety.jerk[0] (z), m/s^3 */
    30.0,                 /* [75] safety.jerk[1] (phi), rad/s^3 */
    30.0,                 /* [76] safety.jerk[2] (theta), rad/s^3 */
    0.05,                 /* [77] MB_P_SAFETY_SATURATION_TIME: safety.saturation_time, s */
    0.0,                  /* [78] MB_P_SAFETY_PARK_POSE: safety.park_pose[0] (z), m */
    0.0,                  /* [79] safety.park_pose[1] (phi), rad */
    0.0,                  /* [80] safety.park_pose[2] (theta), rad */
};

/* as many values as the layout has: a value lost or added while editing stops the build here instead
 * of shifting the vector (C99 has no static assertion: an array of negative size is the error) */
typedef char mb_params_must_hold_MB_N_PARAMS_values[sizeof mb_params / sizeof mb_params[0] == MB_N_PARAMS ? 1 : -1];

#endif /* MB_PARAMS_H */
