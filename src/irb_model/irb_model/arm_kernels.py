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
    out = np.empty(len(q))
    _stage_torque_into(q, qd, tau, constants, coupling, flags, out, np.empty((2, len(q))))
    return out


@njit(cache=True)
def _stage_torque_into(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, constants: np.ndarray, coupling: np.ndarray,
                       flags: int, total: np.ndarray, work: np.ndarray) -> None:
    """stage_torque written into `total`, with a (2, n) `work` array (no allocation)."""
    n = len(q)
    for i in range(n):
        total[i] = tau[i]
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
    speed, motor = work[0], work[1]
    if coupled:
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += coupling[i, j] * qd[j]
            speed[i] = s
    else:
        for i in range(n):
            speed[i] = qd[i]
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


# -- the rigid body: Featherstone's articulated-body algorithm for a chain of revolute joints ----------------------
# A model's kinematic tree as one (n, TREE_COLUMNS) array, so the compiled step takes it as one argument:
R0, P0, AXIS0, KIND, PARENT, ARMATURE, MASS, COM0, IC0 = 0, 9, 12, 15, 16, 17, 18, 19, 22  # offsets in a row
TREE_COLUMNS = IC0 + 9
RX, RY, RZ, R_UNALIGNED = range(4)  # joint kinds (Pinocchio's JointModelRX, RY, RZ, RevoluteUnaligned)
_KINDS = {'JointModelRX': RX, 'JointModelRY': RY, 'JointModelRZ': RZ, 'JointModelRevoluteUnaligned': R_UNALIGNED}
_AXES = {RX: (1.0, 0.0, 0.0), RY: (0.0, 1.0, 0.0), RZ: (0.0, 0.0, 1.0)}


def tree_arrays(model, tool_frame: int) -> tuple[np.ndarray, np.ndarray] | None:  # noqa: ANN001 - pin.Model
    """(tree, tool) of a Pinocchio model for `aba` and `rk4_arm`, or None when a joint is not a one-dof revolute
    joint (the compiled rigid body covers chains of those). tree row i: joint i's placement in its parent (R, p),
    its axis, kind and parent row (-1: the base), the armature, and its body's mass, centre of mass and rotational
    inertia about that centre (in the joint's frame, as Pinocchio holds them); tool: the gravity vector, the tool
    frame's joint row and its placement in that joint's frame (R, p) (row -1 where the model has no frame
    `tool_frame`)."""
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
        tree[i, MASS], tree[i, COM0:IC0], tree[i, IC0:] = inertia.mass, inertia.lever, inertia.inertia.ravel()
    gravity = np.asarray(model.gravity.linear, dtype=float)
    if not 0 <= tool_frame < model.nframes:  # no such frame (a URDF without tool0): no tool force to take
        return tree, np.concatenate([gravity, [-1.0], np.eye(3).ravel(), np.zeros(3)])
    frame = model.frames[tool_frame]
    tool = np.concatenate([gravity, [frame.parentJoint - 1], frame.placement.rotation.ravel(),
                           frame.placement.translation])
    return tree, tool


# offsets in aba's workspace row of a joint (all in base axes, about the base's origin)
_R, _P, _S, _V, _C, _IA, _PA, _U, _A, _WORK = 0, 9, 12, 18, 24, 30, 66, 72, 78, 84
_SCRATCH = 27  # aba's per-joint scratch values


@njit(cache=True)
def aba(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, tree: np.ndarray, tool: np.ndarray, force: np.ndarray,
        with_force: bool) -> np.ndarray:
    """qdd of the rigid body with the armature (_aba_into, which says how), in a new array."""
    n = len(q)
    out = np.empty(n)
    _aba_into(q, qd, tau, tree, tool, force, with_force, np.empty((n, _WORK)), np.empty((3, n)), np.empty(_SCRATCH),
              out)
    return out


@njit(cache=True)
def _aba_into(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, tree: np.ndarray, tool: np.ndarray,
              force: np.ndarray, with_force: bool, w: np.ndarray, vectors: np.ndarray, scratch: np.ndarray,
              qdd: np.ndarray) -> None:
    """qdd of M(q) qdd + C(q, qd) qd + g(q) = tau + J_v(q)^T force (with_force; force [N] in base axes at the tool
    frame's origin), the armature on M's diagonal: the articulated-body algorithm (Featherstone, Rigid Body
    Dynamics Algorithms, 2008, tab. 7.1) with every spatial quantity in base axes about the base's origin (what
    Pinocchio's aba calls the WORLD convention: articulated inertias pass to the parent by a sum, and each body's
    inertia is placed by its rotation and centre of mass alone), as scalar loops over
    caller-owned arrays (w: (n, _WORK), vectors: (3, n), scratch: _SCRATCH values), the result into qdd."""
    n = len(q)
    inv_d, u, torque = vectors[0], vectors[1], vectors[2]
    # scratch, per joint and reused: local R (9), the world com h (3), R I_c (9), I v (6)
    local, h, rot, f = scratch[0:9], scratch[9:12], scratch[12:21], scratch[21:27]
    for i in range(n):
        row, wi = tree[i], w[i]
        parent = int(row[PARENT])
        kind, angle = int(row[KIND]), q[i]
        c, s = np.cos(angle), np.sin(angle)
        # the joint's rotation Rj (Pinocchio's closed forms for RX, RY, RZ; Rodrigues for an unaligned axis)
        if kind == RX:
            j00, j01, j02, j10, j11, j12, j20, j21, j22 = 1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c
        elif kind == RY:
            j00, j01, j02, j10, j11, j12, j20, j21, j22 = c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c
        elif kind == RZ:
            j00, j01, j02, j10, j11, j12, j20, j21, j22 = c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0
        else:
            x, y, z = row[AXIS0], row[AXIS0 + 1], row[AXIS0 + 2]
            t = 1.0 - c
            j00, j01, j02 = c + x * x * t, x * y * t - z * s, x * z * t + y * s
            j10, j11, j12 = y * x * t + z * s, c + y * y * t, y * z * t - x * s
            j20, j21, j22 = z * x * t - y * s, z * y * t + x * s, c + z * z * t
        # local = placement R_p Rj; world R = R_parent local, p = R_parent p_p + p_parent
        for a in range(3):
            r0, r1, r2 = row[R0 + 3 * a], row[R0 + 3 * a + 1], row[R0 + 3 * a + 2]
            local[3 * a] = r0 * j00 + r1 * j10 + r2 * j20
            local[3 * a + 1] = r0 * j01 + r1 * j11 + r2 * j21
            local[3 * a + 2] = r0 * j02 + r1 * j12 + r2 * j22
        if parent >= 0:
            wp = w[parent]
            for a in range(3):
                for b in range(3):
                    wi[_R + 3 * a + b] = (wp[_R + 3 * a] * local[b] + wp[_R + 3 * a + 1] * local[3 + b]
                                          + wp[_R + 3 * a + 2] * local[6 + b])
                wi[_P + a] = (wp[_R + 3 * a] * row[P0] + wp[_R + 3 * a + 1] * row[P0 + 1]
                              + wp[_R + 3 * a + 2] * row[P0 + 2] + wp[_P + a])
            for k in range(6):
                wi[_V + k] = wp[_V + k]
        else:
            for k in range(9):
                wi[_R + k] = local[k]
            for a in range(3):
                wi[_P + a] = row[P0 + a]
            for k in range(6):
                wi[_V + k] = 0.0
        # S = (p x z, z) with z = R axis; v = v_parent + S qd; c = v x (S qd)
        z0 = wi[_R] * row[AXIS0] + wi[_R + 1] * row[AXIS0 + 1] + wi[_R + 2] * row[AXIS0 + 2]
        z1 = wi[_R + 3] * row[AXIS0] + wi[_R + 4] * row[AXIS0 + 1] + wi[_R + 5] * row[AXIS0 + 2]
        z2 = wi[_R + 6] * row[AXIS0] + wi[_R + 7] * row[AXIS0 + 1] + wi[_R + 8] * row[AXIS0 + 2]
        p0, p1, p2 = wi[_P], wi[_P + 1], wi[_P + 2]
        wi[_S], wi[_S + 1], wi[_S + 2] = p1 * z2 - p2 * z1, p2 * z0 - p0 * z2, p0 * z1 - p1 * z0
        wi[_S + 3], wi[_S + 4], wi[_S + 5] = z0, z1, z2
        for k in range(6):
            wi[_V + k] += wi[_S + k] * qd[i]
        l0, l1, l2 = wi[_S] * qd[i], wi[_S + 1] * qd[i], wi[_S + 2] * qd[i]
        g0, g1, g2 = z0 * qd[i], z1 * qd[i], z2 * qd[i]
        v0, v1, v2, w0, w1, w2 = wi[_V], wi[_V + 1], wi[_V + 2], wi[_V + 3], wi[_V + 4], wi[_V + 5]
        # motion cross (v, w) x (l, g) = (w x l + v x g, w x g)
        wi[_C] = w1 * l2 - w2 * l1 + v1 * g2 - v2 * g1
        wi[_C + 1] = w2 * l0 - w0 * l2 + v2 * g0 - v0 * g2
        wi[_C + 2] = w0 * l1 - w1 * l0 + v0 * g1 - v1 * g0
        wi[_C + 3] = w1 * g2 - w2 * g1
        wi[_C + 4] = w2 * g0 - w0 * g2
        wi[_C + 5] = w0 * g1 - w1 * g0
        # the body's inertia about the origin: m, com h = R c + p, I_w = R I_c R^T (I_c about the com)
        mass, ic = row[MASS], row[IC0:IC0 + 9]
        for a in range(3):
            h[a] = (wi[_R + 3 * a] * row[COM0] + wi[_R + 3 * a + 1] * row[COM0 + 1]
                    + wi[_R + 3 * a + 2] * row[COM0 + 2] + wi[_P + a])
        for a in range(3):
            for b in range(3):
                rot[3 * a + b] = (wi[_R + 3 * a] * ic[b] + wi[_R + 3 * a + 1] * ic[3 + b]
                                  + wi[_R + 3 * a + 2] * ic[6 + b])
        ia = wi[_IA:_IA + 36]
        for a in range(3):
            for b in range(3):
                iw = (rot[3 * a] * wi[_R + 3 * b] + rot[3 * a + 1] * wi[_R + 3 * b + 1]
                      + rot[3 * a + 2] * wi[_R + 3 * b + 2])  # R I_c R^T
                hh = -(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]) * (1.0 if a == b else 0.0) + h[a] * h[b]
                ia[6 * (3 + a) + 3 + b] = iw - mass * hh  # I_w - m [h]x [h]x
                ia[6 * a + b] = mass if a == b else 0.0
        # the off-diagonal blocks: lower left m [h]x, upper right its transpose -m [h]x
        mh0, mh1, mh2 = mass * h[0], mass * h[1], mass * h[2]
        ia[6 * 3 + 0], ia[6 * 3 + 1], ia[6 * 3 + 2] = 0.0, -mh2, mh1
        ia[6 * 4 + 0], ia[6 * 4 + 1], ia[6 * 4 + 2] = mh2, 0.0, -mh0
        ia[6 * 5 + 0], ia[6 * 5 + 1], ia[6 * 5 + 2] = -mh1, mh0, 0.0
        for a in range(3):
            for b in range(3):
                ia[6 * a + 3 + b] = ia[6 * (3 + b) + a]
        # p = v x* (I v) = (w x f, w x n + v x f), (f, n) = I v
        for a in range(6):
            total = 0.0
            for b in range(6):
                total += ia[6 * a + b] * wi[_V + b]
            f[a] = total
        wi[_PA] = w1 * f[2] - w2 * f[1]
        wi[_PA + 1] = w2 * f[0] - w0 * f[2]
        wi[_PA + 2] = w0 * f[1] - w1 * f[0]
        wi[_PA + 3] = w1 * f[5] - w2 * f[4] + v1 * f[2] - v2 * f[1]
        wi[_PA + 4] = w2 * f[3] - w0 * f[5] + v2 * f[0] - v0 * f[2]
        wi[_PA + 5] = w0 * f[4] - w1 * f[3] + v0 * f[1] - v1 * f[0]
    for i in range(n):
        torque[i] = tau[i]
    j = int(tool[3])
    if with_force and j >= 0:  # tau += J_v^T F: column i of J_v is z_i x (p_tool - p_i) in base axes, the tool's
        #                        chain (a tool frame on the base moves with no joint)
        wj = w[j]
        t0 = wj[_R] * tool[13] + wj[_R + 1] * tool[14] + wj[_R + 2] * tool[15] + wj[_P]
        t1 = wj[_R + 3] * tool[13] + wj[_R + 4] * tool[14] + wj[_R + 5] * tool[15] + wj[_P + 1]
        t2 = wj[_R + 6] * tool[13] + wj[_R + 7] * tool[14] + wj[_R + 8] * tool[15] + wj[_P + 2]
        while j >= 0:
            wj = w[j]
            z0, z1, z2 = wj[_S + 3], wj[_S + 4], wj[_S + 5]
            d0, d1, d2 = t0 - wj[_P], t1 - wj[_P + 1], t2 - wj[_P + 2]
            torque[j] += ((z1 * d2 - z2 * d1) * force[0] + (z2 * d0 - z0 * d2) * force[1]
                          + (z0 * d1 - z1 * d0) * force[2])
            j = int(tree[j, PARENT])
    for i in range(n - 1, -1, -1):
        wi = w[i]
        ia = wi[_IA:_IA + 36]
        dot_su, dot_sp = 0.0, 0.0
        for a in range(6):
            total = 0.0
            for b in range(6):
                total += ia[6 * a + b] * wi[_S + b]
            wi[_U + a] = total
            dot_su += wi[_S + a] * total
            dot_sp += wi[_S + a] * wi[_PA + a]
        inv_d[i] = 1.0 / (dot_su + tree[i, ARMATURE])
        u[i] = torque[i] - dot_sp
        parent = int(tree[i, PARENT])
        if parent < 0:
            continue
        wp = w[parent]
        ratio = u[i] * inv_d[i]
        for a in range(6):  # Ia = IA - U U^T / D; pa = pA + Ia c + U u / D; both summed into the parent's
            total = wi[_PA + a] + wi[_U + a] * ratio
            scaled = wi[_U + a] * inv_d[i]
            for b in range(6):
                reduced = ia[6 * a + b] - scaled * wi[_U + b]
                total += reduced * wi[_C + b]
                wp[_IA + 6 * a + b] += reduced
            wp[_PA + a] += total
    for i in range(n):
        wi = w[i]
        parent = int(tree[i, PARENT])
        for k in range(6):
            base = (w[parent, _A + k] if parent >= 0 else (-tool[k] if k < 3 else 0.0))  # the base: up at g
            wi[_A + k] = base + wi[_C + k]
        total = 0.0
        for k in range(6):
            total += wi[_U + k] * wi[_A + k]
        qdd[i] = (u[i] - total) * inv_d[i]
        for k in range(6):
            wi[_A + k] += wi[_S + k] * qdd[i]


@njit(cache=True)
def rk4_arm(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float, constants: np.ndarray, coupling: np.ndarray,
            flags: int, tree: np.ndarray, tool: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One classical Runge-Kutta step of the whole arm plant (irb_model.integrator.rk4_step of
    ArmPlant.acceleration), compiled as one call: in each stage the end stops and the drives' friction
    (stage_torque), the tool force `force` (J_v^T F at the stage's pose; zero: none) and the rigid body (aba);
    the stage arithmetic is rk4_step's, element by element, in its order."""
    n = len(q)
    with_force = force[0] != 0.0 or force[1] != 0.0 or force[2] != 0.0
    half = 0.5 * dt
    buf = np.empty((12, n))  # stage q, v, torque; a1..a4; v2..v4; the friction's work (2)
    q_stage, v_stage, torque, work = buf[0], buf[1], buf[2], buf[10:12]
    accelerations, velocities = buf[3:7], buf[7:10]
    w, vectors, scratch = np.empty((n, _WORK)), np.empty((3, n)), np.empty(_SCRATCH)
    for k in range(n):
        q_stage[k], v_stage[k] = q[k], qd[k]
    for stage in range(4):
        if stage > 0:  # the stage's state from the start and the previous stage's velocity and acceleration
            h = dt if stage == 3 else half
            previous_v = qd if stage == 1 else velocities[stage - 2]
            previous_a = accelerations[stage - 1]
            for k in range(n):
                q_stage[k] = q[k] + h * previous_v[k]
                v_stage[k] = qd[k] + h * previous_a[k]
                velocities[stage - 1, k] = v_stage[k]
        _stage_torque_into(q_stage, v_stage, tau, constants, coupling, flags, torque, work)
        _aba_into(q_stage, v_stage, torque, tree, tool, force, with_force, w, vectors, scratch,
                  accelerations[stage])
    sixth = dt / 6.0
    q_next, qd_next = np.empty(n), np.empty(n)
    v2, v3, v4 = velocities[0], velocities[1], velocities[2]
    a1, a2, a3, a4 = accelerations[0], accelerations[1], accelerations[2], accelerations[3]
    for k in range(n):  # rk4_step's combination
        q_next[k] = q[k] + sixth * ((qd[k] + 2.0 * (v2[k] + v3[k])) + v4[k])
        qd_next[k] = qd[k] + sixth * ((a1[k] + 2.0 * (a2[k] + a3[k])) + a4[k])
    return q_next, qd_next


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


def warm_up() -> None:
    """Compile every kernel the simulator calls (or load them from numba's cache beside this file), on the IRB
    140: `make setup` runs it, so that no run waits for numba (about 10 s of compiling, once)."""
    from irb_model.arm_plant import ArmPlant
    from irb_model.robots import load_robot

    plant = ArmPlant(load_robot('irb140'))
    arguments = plant.compiled_arguments()
    n = plant.arm.n
    state = np.zeros(n)
    rk4_arm(state, state, state, 1e-3, *arguments)
    sim_step(state, state, state, np.ones(n), 1e-3, np.zeros(5), np.zeros(0), 0, np.zeros(0), 0, *arguments)
    aba(state, state, state, arguments[3], arguments[4], np.zeros(3), False)
    stage_torque(state, state, state, arguments[0], arguments[1], arguments[2])


if __name__ == '__main__':
    warm_up()
