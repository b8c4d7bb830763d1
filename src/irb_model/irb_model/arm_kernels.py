"""The arm plant's step compiled (ROS-free; numba, compiled on first use and cached on disk).

One RK4 step of ArmPlant.acceleration is one call (rk4_arm): in each stage the drives' friction (irb_model.arm's
Drives.friction: Coulomb with its Stribeck excess and viscous on the motor side through the coupling, plus an
offset) and the end stops' torque (stage_torque), the tool force as J_v^T F, and the rigid body by the
articulated-body algorithm (aba) over the model's tree (tree_arrays: chains of revolute joints, the armature on
M's diagonal), then the classical Runge-Kutta combination. Why numba and this: numba cannot call Pinocchio, and
each crossing between Python and compiled code costs a microsecond or more (nine a step with Pinocchio's aba
in between); Pinocchio's CasADi bindings that would compile the whole step are not in the PyPI wheel (building
them takes minutes of g++ and GBs, more than `make setup` should ask). Pinocchio stays the reference: aba here
agrees with pin.aba to 1e-15 relative, the step with the numpy path (irb_model.integrator.rk4_step of
ArmPlant.acceleration, the test oracle) to rounding (test_arm_kernels.py); numba's exp and sin are the C
library's where numpy may use its own, so not always to the bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

LOWER, UPPER, STIFFNESS, DAMPING, COULOMB, EXCESS, INVERSE_VS, VISCOUS, OFFSET = range(9)  # rows of `constants`


def plant_constants(lower: np.ndarray, upper: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
                    drives) -> np.ndarray:  # noqa: ANN001 - irb_model.arm.Drives
    """The (9, n) array stage_torque reads (one argument instead of nine: numba checks each argument's type)."""
    return np.ascontiguousarray(np.vstack([lower, upper, stiffness, damping, drives.coulomb, drives._stribeck_excess,
                                           drives._inverse_vs, drives.viscous, drives.offset]), dtype=float)


@njit(cache=True)
def stage_torque(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, constants: np.ndarray, coupling: np.ndarray,
                 flags: int) -> np.ndarray:
    """tau + tau_stop(q, qd) - f(qd): the torque aba gets in one RK4 stage (ArmPlant.acceleration); `constants`
    from plant_constants, `flags` bit 0: end stops on, bit 1: the drives are coupled."""
    n = len(q)
    total = tau.copy()
    if flags & 1:
        beyond_any = False
        for i in range(n):
            if q[i] < constants[LOWER, i] or q[i] > constants[UPPER, i]:
                beyond_any = True
        if beyond_any:
            for i in range(n):
                beyond = min(q[i] - constants[LOWER, i], 0.0) + max(q[i] - constants[UPPER, i], 0.0)
                stop = -constants[STIFFNESS, i] * beyond - constants[DAMPING, i] * qd[i] if beyond != 0.0 else 0.0
                total[i] = total[i] + stop
    coupled = (flags & 2) != 0
    speed = np.empty(n)
    if coupled:
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += coupling[i, j] * qd[j]
            speed[i] = s
    else:
        speed[:] = qd
    motor = np.empty(n)
    for i in range(n):
        scaled = speed[i] * constants[INVERSE_VS, i]
        motor[i] = (np.sign(speed[i]) * (constants[COULOMB, i] + constants[EXCESS, i] * np.exp(-scaled * scaled))
                    + constants[VISCOUS, i] * speed[i])
        motor[i] = motor[i] + constants[OFFSET, i]
    if coupled:
        for j in range(n):
            s = 0.0
            for i in range(n):
                s += coupling[i, j] * motor[i]
            total[j] = total[j] - s
    else:
        for i in range(n):
            total[i] = total[i] - motor[i]
    return total


@njit(cache=True)
def combined(q: np.ndarray, qd: np.ndarray, v2: np.ndarray, v3: np.ndarray, v4: np.ndarray, a1: np.ndarray,
             a2: np.ndarray, a3: np.ndarray, a4: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The RK4 step's end state (irb_model.integrator.rk4_step's last line)."""
    sixth = dt / 6.0
    return q + sixth * (qd + 2.0 * (v2 + v3) + v4), qd + sixth * (a1 + 2.0 * (a2 + a3) + a4)


# -- the rigid body: Featherstone's articulated-body algorithm for a chain of revolute joints ----------------------
# A model's kinematic tree as one (n, TREE_COLUMNS) array, so the compiled step takes it as one argument:
R0, P0, AXIS0, KIND, PARENT, ARMATURE, INERTIA0 = 0, 9, 12, 15, 16, 17, 18  # column offsets in a `tree` row
TREE_COLUMNS = INERTIA0 + 36
RX, RY, RZ, R_UNALIGNED = range(4)  # joint kinds (Pinocchio's JointModelRX, RY, RZ, RevoluteUnaligned)
_KINDS = {'JointModelRX': RX, 'JointModelRY': RY, 'JointModelRZ': RZ, 'JointModelRevoluteUnaligned': R_UNALIGNED}
_AXES = {RX: (1.0, 0.0, 0.0), RY: (0.0, 1.0, 0.0), RZ: (0.0, 0.0, 1.0)}


def tree_arrays(model, tool_frame: int) -> tuple[np.ndarray, np.ndarray] | None:  # noqa: ANN001 - pin.Model
    """(tree, tool) of a Pinocchio model for `aba` and `rk4_arm`, or None when a joint is not a one-dof revolute
    joint (the compiled rigid body covers chains of those). tree row i: joint i's placement in its parent (R, p),
    its axis, kind and parent row (-1: the base), the armature, and the 6x6 spatial inertia of its body (Pinocchio's
    (linear, angular) order, about the joint's origin); tool: the gravity vector, the tool frame's joint row and
    its placement in that joint's frame (R, p)."""
    n = model.njoints - 1
    tree = np.zeros((n, TREE_COLUMNS))
    for i in range(n):
        joint = model.joints[i + 1]
        kind = _KINDS.get(joint.shortname())
        if kind is None or joint.nq != 1 or joint.nv != 1:
            return None
        axis = np.asarray(_AXES[kind] if kind != R_UNALIGNED else joint.extract().axis, dtype=float)
        placement, inertia = model.jointPlacements[i + 1], model.inertias[i + 1]
        tree[i, R0:P0], tree[i, P0:AXIS0] = placement.rotation.ravel(), placement.translation
        tree[i, AXIS0:KIND], tree[i, KIND], tree[i, PARENT] = axis, kind, model.parents[i + 1] - 1
        tree[i, ARMATURE] = model.armature[i]
        tree[i, INERTIA0:] = inertia.matrix().ravel()
    frame = model.frames[tool_frame]
    tool = np.concatenate([np.asarray(model.gravity.linear, dtype=float), [frame.parentJoint - 1],
                           frame.placement.rotation.ravel(), frame.placement.translation])
    return tree, tool


@njit(cache=True)
def _joint_rotation(kind: int, axis: np.ndarray, angle: float) -> np.ndarray:
    """The rotation of a revolute joint at `angle` (Pinocchio's closed forms for RX, RY, RZ; Rodrigues else)."""
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros((3, 3))
    if kind == RX:
        r[0, 0], r[1, 1], r[1, 2], r[2, 1], r[2, 2] = 1.0, c, -s, s, c
    elif kind == RY:
        r[0, 0], r[0, 2], r[1, 1], r[2, 0], r[2, 2] = c, s, 1.0, -s, c
    elif kind == RZ:
        r[0, 0], r[0, 1], r[1, 0], r[1, 1], r[2, 2] = c, -s, s, c, 1.0
    else:
        x, y, z = axis[0], axis[1], axis[2]
        v = 1.0 - c
        r[0, 0], r[0, 1], r[0, 2] = c + x * x * v, x * y * v - z * s, x * z * v + y * s
        r[1, 0], r[1, 1], r[1, 2] = y * x * v + z * s, c + y * y * v, y * z * v - x * s
        r[2, 0], r[2, 1], r[2, 2] = z * x * v - y * s, z * y * v + x * s, c + z * z * v
    return r


@njit(cache=True)
def _transform(rotation: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    """out = X* of the placement (rotation, p): a force (f, n) in the child's frame -> (R f, R n + p x R f) in the
    parent's; its transpose maps a motion (v, w) from the parent's frame into the child's."""
    out[:] = 0.0
    for i in range(3):
        for j in range(3):
            out[i, j] = out[i + 3, j + 3] = rotation[i, j]
    for j in range(3):  # the lower left block [p]x R
        out[3, j] = p[1] * rotation[2, j] - p[2] * rotation[1, j]
        out[4, j] = p[2] * rotation[0, j] - p[0] * rotation[2, j]
        out[5, j] = p[0] * rotation[1, j] - p[1] * rotation[0, j]


@njit(cache=True)
def _motion_into_child(x: np.ndarray, motion: np.ndarray, out: np.ndarray) -> None:
    """out = X*^T motion (a parent's spatial motion in the child's frame)."""
    for i in range(6):
        s = 0.0
        for k in range(6):
            s += x[k, i] * motion[k]
        out[i] = s


@njit(cache=True)
def _cross_into(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float, out: np.ndarray,
                at: int) -> None:
    out[at] = a1 * b2 - a2 * b1
    out[at + 1] = a2 * b0 - a0 * b2
    out[at + 2] = a0 * b1 - a1 * b0


@njit(cache=True)
def aba(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, tree: np.ndarray, tool: np.ndarray, force: np.ndarray,
        with_force: bool) -> np.ndarray:
    """qdd of M(q) qdd + C(q, qd) qd + g(q) = tau + J_v(q)^T force (with_force; force [N] in base axes at the tool
    frame's origin), the armature on M's diagonal: the articulated-body algorithm (Featherstone, Rigid Body
    Dynamics Algorithms, 2008, tab. 7.1) in the joints' frames, as Pinocchio's aba computes it; loops over
    preallocated arrays (numpy's small-matrix calls cost more than the arithmetic)."""
    n = len(q)
    transforms = np.empty((n, 6, 6))  # X*_i: joint i's frame -> its parent's (forces); X*_i^T: motions back
    world_r, world_p = np.empty((n, 3, 3)), np.empty((n, 3))
    velocity, bias = np.empty((n, 6)), np.empty((n, 6))
    articulated, bias_force = np.empty((n, 6, 6)), np.empty((n, 6))
    rotation, h = np.empty((3, 3)), np.empty(6)
    for i in range(n):
        row = tree[i]
        parent = int(row[PARENT])
        joint = _joint_rotation(int(row[KIND]), row[AXIS0:KIND], q[i])
        for a in range(3):
            for b in range(3):
                rotation[a, b] = row[R0 + 3 * a] * joint[0, b] + row[R0 + 3 * a + 1] * joint[1, b] + \
                    row[R0 + 3 * a + 2] * joint[2, b]
        x = transforms[i]
        _transform(rotation, row[P0:AXIS0], x)
        v = velocity[i]
        if parent >= 0:
            for a in range(3):
                world_p[i, a] = world_p[parent, a]
                for b in range(3):
                    world_r[i, a, b] = (world_r[parent, a, 0] * rotation[0, b] + world_r[parent, a, 1] *
                                        rotation[1, b] + world_r[parent, a, 2] * rotation[2, b])
                    world_p[i, a] += world_r[parent, a, b] * row[P0 + b]
            _motion_into_child(x, velocity[parent], v)
        else:
            world_r[i], world_p[i], v[:] = rotation, row[P0:AXIS0], 0.0
        s0, s1, s2 = row[AXIS0] * qd[i], row[AXIS0 + 1] * qd[i], row[AXIS0 + 2] * qd[i]
        v[3] += s0
        v[4] += s1
        v[5] += s2
        _cross_into(v[0], v[1], v[2], s0, s1, s2, bias[i], 0)  # c_i = v_i x (S_i qd_i)
        _cross_into(v[3], v[4], v[5], s0, s1, s2, bias[i], 3)
        ia = articulated[i]
        for a in range(6):
            total = 0.0
            for b in range(6):
                ia[a, b] = row[INERTIA0 + 6 * a + b]
                total += ia[a, b] * v[b]
            h[a] = total
        # p_i = v_i x* (I_i v_i) = (w x h_lin, w x h_ang + v x h_lin)
        pf = bias_force[i]
        _cross_into(v[3], v[4], v[5], h[0], h[1], h[2], pf, 0)
        _cross_into(v[3], v[4], v[5], h[3], h[4], h[5], pf, 3)
        pf[3] += v[1] * h[2] - v[2] * h[1]
        pf[4] += v[2] * h[0] - v[0] * h[2]
        pf[5] += v[0] * h[1] - v[1] * h[0]
    torque = tau.copy()
    if with_force:  # tau += J_v^T F: column i of J_v is a_i x (p_tool - o_i) in base axes, for the tool's chain
        j = int(tool[3])
        tool_position = np.empty(3)
        for a in range(3):
            tool_position[a] = world_p[j, a] + (world_r[j, a, 0] * tool[13] + world_r[j, a, 1] * tool[14] +
                                                world_r[j, a, 2] * tool[15])
        while j >= 0:
            axis_world = world_r[j] @ tree[j, AXIS0:KIND]
            arm_ = tool_position - world_p[j]
            torque[j] += ((axis_world[1] * arm_[2] - axis_world[2] * arm_[1]) * force[0] +
                          (axis_world[2] * arm_[0] - axis_world[0] * arm_[2]) * force[1] +
                          (axis_world[0] * arm_[1] - axis_world[1] * arm_[0]) * force[2])
            j = int(tree[j, PARENT])
    gain, inverse_d, u = np.empty((n, 6)), np.empty(n), np.empty(n)
    reduced, product, passed = np.empty((6, 6)), np.empty((6, 6)), np.empty(6)
    for i in range(n - 1, -1, -1):
        a0, a1, a2 = tree[i, AXIS0], tree[i, AXIS0 + 1], tree[i, AXIS0 + 2]
        ia, g = articulated[i], gain[i]
        for a in range(6):
            g[a] = ia[a, 3] * a0 + ia[a, 4] * a1 + ia[a, 5] * a2
        inverse_d[i] = 1.0 / (a0 * g[3] + a1 * g[4] + a2 * g[5] + tree[i, ARMATURE])
        pf = bias_force[i]
        u[i] = torque[i] - (a0 * pf[3] + a1 * pf[4] + a2 * pf[5])
        parent = int(tree[i, PARENT])
        if parent < 0:
            continue
        c = bias[i]
        for a in range(6):
            for b in range(6):
                reduced[a, b] = ia[a, b] - g[a] * g[b] * inverse_d[i]
        for a in range(6):
            total = pf[a] + g[a] * (u[i] * inverse_d[i])
            for b in range(6):
                total += reduced[a, b] * c[b]
            passed[a] = total
        x = transforms[i]
        for a in range(6):  # product = X* reduced
            for b in range(6):
                total = 0.0
                for k in range(6):
                    total += x[a, k] * reduced[k, b]
                product[a, b] = total
        target, target_force = articulated[parent], bias_force[parent]
        for a in range(6):  # IA_parent += X* reduced X*^T, p_parent += X* passed
            total = 0.0
            for k in range(6):
                total += x[a, k] * passed[k]
            target_force[a] += total
            for b in range(6):
                total = 0.0
                for k in range(6):
                    total += product[a, k] * x[b, k]
                target[a, b] += total
    qdd = np.empty(n)
    acceleration = np.empty((n, 6))
    base = np.zeros(6)
    base[:3] = -tool[:3]  # the base accelerates up at g: gravity for every body
    for i in range(n):
        parent = int(tree[i, PARENT])
        a = acceleration[i]
        _motion_into_child(transforms[i], acceleration[parent] if parent >= 0 else base, a)
        g = gain[i]
        total = 0.0
        for k in range(6):
            a[k] += bias[i, k]
            total += g[k] * a[k]
        qdd[i] = (u[i] - total) * inverse_d[i]
        a[3] += tree[i, AXIS0] * qdd[i]
        a[4] += tree[i, AXIS0 + 1] * qdd[i]
        a[5] += tree[i, AXIS0 + 2] * qdd[i]
    return qdd


@njit(cache=True)
def rk4_arm(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float, constants: np.ndarray, coupling: np.ndarray,
            flags: int, tree: np.ndarray, tool: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One classical Runge-Kutta step of the whole arm plant (irb_model.integrator.rk4_step of
    ArmPlant.acceleration), compiled as one call: in each stage the end stops and the drives' friction
    (stage_torque), the tool force `force` (J_v^T F at the stage's pose; zero: none) and the rigid body (aba)."""
    with_force = force[0] != 0.0 or force[1] != 0.0 or force[2] != 0.0
    half = 0.5 * dt
    a1 = aba(q, qd, stage_torque(q, qd, tau, constants, coupling, flags), tree, tool, force, with_force)
    q2, v2 = q + half * qd, qd + half * a1
    a2 = aba(q2, v2, stage_torque(q2, v2, tau, constants, coupling, flags), tree, tool, force, with_force)
    q3, v3 = q + half * v2, qd + half * a2
    a3 = aba(q3, v3, stage_torque(q3, v3, tau, constants, coupling, flags), tree, tool, force, with_force)
    q4, v4 = q + dt * v3, qd + dt * a3
    a4 = aba(q4, v4, stage_torque(q4, v4, tau, constants, coupling, flags), tree, tool, force, with_force)
    return combined(q, qd, v2, v3, v4, a1, a2, a3, a4, dt)


TORQUE_NOISE, POSITION_NOISE, VELOCITY_NOISE, POSITION_RESOLUTION, VELOCITY_RESOLUTION = range(5)  # imperfections


@njit(cache=True)
def _noisy(values: np.ndarray, std: float, block: np.ndarray, used: int) -> tuple[np.ndarray, int]:
    """values + std x the next len(values) draws of `block` (none drawn when std is 0): the next `used`."""
    if std <= 0.0:
        return values.copy(), used
    out = np.empty(len(values))
    for i in range(len(values)):
        out[i] = values[i] + std * block[used + i]
    return out, used + len(values)


@njit(cache=True)
def _quantized(values: np.ndarray, resolution: float) -> np.ndarray:
    if resolution <= 0.0:
        return values
    out = np.empty(len(values))
    for i in range(len(values)):
        out[i] = np.rint(values[i] / resolution) * resolution
    return out


@njit(cache=True)
def sim_step(q: np.ndarray, qd: np.ndarray, command: np.ndarray, limit: np.ndarray, dt: float,
             imperfections: np.ndarray, torque_block: np.ndarray, torque_used: int, sensor_block: np.ndarray,
             sensor_used: int, constants: np.ndarray, coupling: np.ndarray, flags: int, tree: np.ndarray,
             tool: np.ndarray, force: np.ndarray) -> tuple:
    """irb_model.simulator.PlantSimulator's step then measure for the arm plant, as one call: the command
    saturated to +-limit, the torque noise added, rk4_arm, then the measurement's white noise and quantization
    (`imperfections` in MeasurementOptions' order: TORQUE_NOISE..VELOCITY_RESOLUTION), the noise read from the
    simulator's blocks of standard normal draws (the caller makes room). Returns (q, qd, applied torque, whether it
    was saturated, whether the state is finite, measured q, measured qd, the blocks' next unused draws); the
    measurement is taken only of a finite state."""
    n = len(q)
    applied = np.empty(n)
    saturated = False
    for i in range(n):
        value = command[i]
        if value > limit[i]:
            value = limit[i]
        elif value < -limit[i]:
            value = -limit[i]
        applied[i] = value
        if value != command[i]:  # also a NaN command, as np.clip and != have it
            saturated = True
    torque, torque_used = _noisy(applied, imperfections[TORQUE_NOISE], torque_block, torque_used)
    q_next, qd_next = rk4_arm(q, qd, torque, dt, constants, coupling, flags, tree, tool, force)
    finite = True
    for i in range(n):
        if not (np.isfinite(q_next[i]) and np.isfinite(qd_next[i])):
            finite = False
    if not finite:
        return q_next, qd_next, applied, saturated, False, q_next, qd_next, torque_used, sensor_used
    q_measured, sensor_used = _noisy(q_next, imperfections[POSITION_NOISE], sensor_block, sensor_used)
    qd_measured, sensor_used = _noisy(qd_next, imperfections[VELOCITY_NOISE], sensor_block, sensor_used)
    return (q_next, qd_next, applied, saturated, True, _quantized(q_measured, imperfections[POSITION_RESOLUTION]),
            _quantized(qd_measured, imperfections[VELOCITY_RESOLUTION]), torque_used, sensor_used)
