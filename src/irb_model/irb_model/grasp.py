"""The gripper's hold on the payload: a friction limit on the force the grasp can transmit, slip, and loss.

Thesis §4.2: at omega = 0.8 rad/s the gripper lost the broom after 44 s, and the wood showed slip marks. Model:
the fingers close across the handle, which lies along the lever-arm axis x of `irb_model.payload` through the
joint axis. Forces across the handle and torques about the joint axis are carried by the fingers' shape (form
closure); only the force *along* the handle is carried by friction. To move with the link, the payload needs
the axial grasp force -D with

    D = m (g cos q + x_c q'^2 + y_c q'')            [N, > 0 pulls the payload outwards along +x]

(Newton along x in the link frame: gravity component g cos q, centripetal x_c q'^2, tangential y_c q'').
While |D| <= `static_force` the payload is held. Beyond it the payload slides along x by s with

    m s'' = D - kinetic_force sign(s') - slip_damping s'

(Coulomb sliding friction plus the damping of rubber pads), and sticks again when s' returns to zero with
|D| <= static_force. Sliding moves the payload's parts (the joint's theta changes with s, eq. 3.6-3.10), and
when the grip reaches an end of the part (`Payload.slip_travel`) the payload is lost: the joint carries the
empty gripper from then on. The defaults are calibrated, not measured: they reproduce the thesis's broom
(held at omega = 0.5, lost at 0.8 after about 40 s, the first slip at once); the broom's weight alone then uses
93 % of the static capacity, which is why so little motion was enough.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from irb_model.errors import InputError
from irb_model.joint6 import CableTubeDisturbance, Joint6Plant, StribeckFriction
from irb_model.params import Joint6Params
from irb_model.payload import Payload, apply_payload


@dataclass(frozen=True)
class GraspOptions:
    """Friction limits of the grasp along the held part: static capacity and sliding friction [N], pad damping
    [N s/m]. For two fingers with normal force N each and friction coefficients mu_s > mu_k: 2 mu_s N, 2 mu_k N."""

    static_force: float = 10.6
    kinetic_force: float = 9.9
    slip_damping: float = 20.0

    def __post_init__(self) -> None:
        for name in ('static_force', 'kinetic_force', 'slip_damping'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f'grasp {name} must be finite and >= 0, got {value!r}')
        if self.kinetic_force > self.static_force:
            raise InputError(f'grasp kinetic_force {self.kinetic_force:g} N must not exceed static_force '
                             f'{self.static_force:g} N')


def axial_load(payload: Payload, q: float, qd: float, qdd: float, g: float) -> float:
    """D = m (g cos q + x_c q'^2 + y_c q'') [N]: the axial force the grasp must cancel to hold `payload`."""
    return (payload.mass * g * math.cos(q) + payload.moment_x * qd * qd + payload.moment_y * qdd)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (np.cross costs 40 us a call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def flange_load_force(arm: Any, load: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """F = m (a_c - g) [N] in base_link axes, per sample (q, qd, qdd: (N, n)): the force a whole arm's gripper
    must exert on the payload `load` (irb_model.arm.LoadData) to carry it along, a_c the acceleration of its
    centre of mass, a_c = a_o + alpha x r + omega x (omega x r) from the frame's classical acceleration a_o, its
    angular velocity omega and acceleration alpha, r = R c. A grasp holding by friction keeps it while |F| stays
    within its static capacity (the moment is taken by the fingers' shape, as for joint 6 above)."""
    import pinocchio as pin

    model, data = arm.model, arm.data
    frame = model.getFrameId(load.frame)
    frames = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    gravity = model.gravity.linear
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    force = np.empty((len(q), 3))
    for k in range(len(q)):
        pin.forwardKinematics(model, data, q[k], qd[k], qdd[k])
        pose = pin.updateFramePlacement(model, data, frame)
        velocity = pin.getFrameVelocity(model, data, frame, frames)
        acceleration = pin.getFrameClassicalAcceleration(model, data, frame, frames)
        r, omega = pose.rotation @ np.asarray(load.com, dtype=float), velocity.angular
        a_c = acceleration.linear + _cross(acceleration.angular, r) + _cross(omega, _cross(omega, r))
        force[k] = load.mass * (a_c - gravity)
    return force


HELD, SLIPPING, LOST = 'held', 'slipping', 'lost'


class GraspedPayloadPlant:
    """Joint 6 carrying a payload in a friction grasp (`irb_model.integrator.Plant`, one joint, float states).

    The arm alone is `arm` (thesis Table 3.2 = the empty gripper); the payload's contribution follows its
    slip s. `advance(dt, q, qd, tau)` integrates the slip over the step (semi-implicit Euler, from the state at
    the step's start) before the simulator integrates the joint.
    """

    joint_names: tuple[str, ...] = ('joint_6',)

    def __init__(self, arm: Joint6Params, payload: Payload, grasp: GraspOptions,
                 stribeck: StribeckFriction | None = None, cable: CableTubeDisturbance | None = None) -> None:
        if not payload.parts:
            raise InputError('a grasped payload needs at least one part')
        self.arm, self.payload, self.grasp = arm, payload, grasp
        self._stribeck_per_ku = None if stribeck is None else stribeck.static_level / arm.ku
        self._stribeck_velocity = None if stribeck is None else stribeck.stribeck_velocity
        self.cable = cable
        self.slip = 0.0  # s [m], along +x
        self.slip_velocity = 0.0  # s' [m/s]
        self.phase = HELD
        self.lost_after_steps: int | None = None
        self.load = 0.0  # D at the last step [N]
        self._steps = 0
        self._rebuild()

    def _rebuild(self) -> None:
        """The joint model for the current slip (or the empty gripper once the payload is lost)."""
        held = None if self.phase == LOST else self.payload.shifted(self.slip)
        params = self.arm if held is None else apply_payload(self.arm, held)
        stribeck = (None if self._stribeck_per_ku is None
                    else StribeckFriction(self._stribeck_per_ku * params.ku, self._stribeck_velocity))
        self.held_payload = held
        self.joint = Joint6Plant(params, stribeck=stribeck, cable=self.cable)

    @property
    def params(self) -> Joint6Params:
        """theta of the joint as it is now (changes while the payload slides; the arm's once it is lost)."""
        return self.joint.params

    def acceleration(self, q: float, qd: float, tau: float) -> float:
        """Eq. 3.11 for the current load, with the Coriolis torque 2 m x_c s' q' of a sliding payload."""
        qdd = self.joint.acceleration(q, qd, tau)
        if self.phase == SLIPPING and self.held_payload is not None:
            qdd -= 2.0 * self.held_payload.moment_x * self.slip_velocity * qd * self.joint.params.ku
        return qdd

    def advance(self, dt: float, q: float, qd: float, tau: float) -> None:
        """One step of the stick-slip law of the module docstring, from the state at the step's start."""
        self._steps += 1
        if self.cable is not None:
            self.cable.advance(dt)
        if self.phase == LOST:
            return
        held = self.held_payload
        load = axial_load(held, q, qd, self.acceleration(q, qd, tau), self.arm.g)
        self.load = load
        grasp = self.grasp
        if self.phase == HELD:
            if abs(load) <= grasp.static_force:
                return
            self.phase = SLIPPING
        direction = math.copysign(1.0, self.slip_velocity if self.slip_velocity != 0.0 else load)
        mass = held.mass
        velocity = self.slip_velocity + dt * (load - grasp.kinetic_force * direction
                                              - grasp.slip_damping * self.slip_velocity) / mass
        if velocity * direction <= 0.0:  # sliding friction stopped the slide within this step
            velocity = 0.0
            if abs(load) <= grasp.static_force:
                self.phase = HELD
        self.slip_velocity = velocity
        self.slip += velocity * dt
        inward, outward = self.payload.slip_travel
        if not -inward < self.slip < outward:
            self.phase, self.slip_velocity = LOST, 0.0
            self.lost_after_steps = self._steps
        self._rebuild()
