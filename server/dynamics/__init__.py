"""Robot model (Puma 560 links 0-2 with Pinocchio), soft joint limits and the plant.

Public API:
    puma560, RobotJoint                 the Pinocchio model of joint 2 (DESIGN §3.6)
    JointCoefficients, gravity_torque_nm
                                        M and g(q) = g_cos cos q + g_sin sin q; vector form
    JointLimits, soft_limit_torque_nm   soft limits (spring-damper beyond +-80 deg)
    PlantState, plant_step, plant_step_scalar
                                        M ddq + g = tau_f + tau_ext + tau_limit, symplectic Euler
    COEF_*, LIM_*, POINT_*              index constants of the vectors and point rows
"""

from ._coefficients import (
    COEF_D_LIMIT,
    COEF_G_COS,
    COEF_G_SIN,
    COEF_INERTIA,
    COEF_K_LIMIT,
    COEF_LIMITS_START,
    COEF_Q_MAX,
    COEF_Q_MIN,
    COEF_SIZE,
    JointCoefficients,
    gravity_torque_nm,
    gravity_torque_sc_nm,
)
from ._errors import DynamicsInputError, ModelStructureError
from ._limits import (
    LIM_D,
    LIM_K,
    LIM_Q_MAX,
    LIM_Q_MIN,
    LIM_SIZE,
    JointLimits,
    soft_limit_scalar_nm,
    soft_limit_torque_nm,
)
from ._plant import PlantState, plant_step, plant_step_scalar
from ._puma560 import (
    COM_FRAME,
    N_POINTS,
    POINT_BASE,
    POINT_JOINT1,
    POINT_JOINT2,
    POINT_TIP,
    PUMA560_LINKS,
    TIP_FRAME,
    DhLink,
    RobotJoint,
    build_full_model,
    puma560,
)

__all__ = [
    "COEF_D_LIMIT",
    "COEF_G_COS",
    "COEF_G_SIN",
    "COEF_INERTIA",
    "COEF_K_LIMIT",
    "COEF_LIMITS_START",
    "COEF_Q_MAX",
    "COEF_Q_MIN",
    "COEF_SIZE",
    "COM_FRAME",
    "LIM_D",
    "LIM_K",
    "LIM_Q_MAX",
    "LIM_Q_MIN",
    "LIM_SIZE",
    "N_POINTS",
    "POINT_BASE",
    "POINT_JOINT1",
    "POINT_JOINT2",
    "POINT_TIP",
    "PUMA560_LINKS",
    "TIP_FRAME",
    "DhLink",
    "DynamicsInputError",
    "JointCoefficients",
    "JointLimits",
    "ModelStructureError",
    "PlantState",
    "RobotJoint",
    "build_full_model",
    "gravity_torque_nm",
    "gravity_torque_sc_nm",
    "plant_step",
    "plant_step_scalar",
    "puma560",
    "soft_limit_scalar_nm",
    "soft_limit_torque_nm",
]
