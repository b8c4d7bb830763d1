"""Payload scenarios of thesis Table 4.1 as changes of the joint-6 parameters (eq. 3.6-3.10).

Frame: the link-6 plane perpendicular to the joint axis, x along the lever arm that eq. 3.3 calls lmx (x points
down at q6 = 0, since k3 > 0 makes q6 = 0 the stable rest), y along lmy. A payload part of mass m_i with its
centre at (x_i, y_i) and inertia I_i about its own centre (axis parallel to joint 6) adds I_i + m_i (x_i^2 + y_i^2)
to J and m_i (x_i, y_i) to the gravity moments (m lmx, m lmy). Friction torques a, b are assumed unchanged (the
load is light next to the arm), so k1 and k2 scale with J/J'. Table 3.2 is taken as the empty gripper.
"""

from __future__ import annotations

from dataclasses import dataclass

from irb_model.errors import InputError
from irb_model.params import Joint6Params


@dataclass(frozen=True)
class PayloadPart:
    """A rigid piece of the payload: mass [kg], centre (x, y) [m], inertia about its centre [kg m^2]."""

    mass: float
    x: float
    y: float
    inertia_about_centre: float


@dataclass(frozen=True)
class Payload:
    name: str
    abbreviation: str
    description: str
    parts: tuple[PayloadPart, ...] = ()
    slip_travel: tuple[float, float] = (0.0, 0.0)  # how far [m] it can slide inwards / outwards (along -x / +x)
                                                    # before the grip leaves the part (irb_model.grasp)

    @property
    def mass(self) -> float:
        return sum(p.mass for p in self.parts)

    @property
    def inertia_about_axis(self) -> float:
        """Added inertia about joint 6 (parallel-axis theorem) [kg m^2]."""
        return sum(p.inertia_about_centre + p.mass * (p.x * p.x + p.y * p.y) for p in self.parts)

    @property
    def moment_x(self) -> float:
        """Added m lmx [kg m]."""
        return sum(p.mass * p.x for p in self.parts)

    @property
    def moment_y(self) -> float:
        """Added m lmy [kg m]."""
        return sum(p.mass * p.y for p in self.parts)


    def shifted(self, distance: float) -> Payload:
        """The payload slid by `distance` [m] along +x in the grasp (irb_model.grasp)."""
        parts = tuple(PayloadPart(p.mass, p.x + distance, p.y, p.inertia_about_centre) for p in self.parts)
        return Payload(self.name, self.abbreviation, self.description, parts, self.slip_travel)


def apply_payload(params: Joint6Params, payload: Payload) -> Joint6Params:
    """theta of the loaded joint, from eq. 3.6-3.10 with J' = J + added inertia."""
    if not payload.parts:
        return params
    inertia = params.inertia
    loaded_inertia = inertia + payload.inertia_about_axis
    scale = inertia / loaded_inertia
    return params.replace(k1=params.k1 * scale, k2=params.k2 * scale,
                          k3=(params.k3 * inertia + payload.moment_x) / loaded_inertia,
                          k4=(params.k4 * inertia + payload.moment_y) / loaded_inertia,
                          ku=1.0 / loaded_inertia)


_STICK_MASS = 0.25  # kg: 1.0 m pine dowel, 25 mm diameter, ~500 kg/m^3
_STICK_LENGTH = 1.0  # m
_STICK_INERTIA = _STICK_MASS * _STICK_LENGTH**2 / 12.0  # slender rod about its centre

PAYLOADS: dict[str, Payload] = {
    'empty': Payload('empty', 'e', 'Empty gripper (the identified case, thesis Table 3.2).'),
    'stick_centre': Payload(
        'stick_centre', 'm',
        'Stick (1.0 m, 0.25 kg) held at its centre, perpendicular to the joint axis: inertia only.',
        (PayloadPart(_STICK_MASS, 0.0, 0.0, _STICK_INERTIA),), slip_travel=(0.5, 0.5)),
    'stick_top': Payload(
        'stick_top', 't',
        'Same stick held 0.25 m from one end, the long end (0.75 m) up at q6 = 0: centre 0.25 m above the axis.',
        (PayloadPart(_STICK_MASS, -0.25, 0.0, _STICK_INERTIA),), slip_travel=(0.25, 0.75)),
    'broom': Payload(
        'broom', 'b',
        'Broom held 0.30 m from the top of its handle, brush down at q6 = 0: handle 1.2 m / 0.45 kg (centre '
        '0.30 m below the grasp), brush head 0.15 m / 0.55 kg on the end of the handle (centre 0.975 m below '
        'the grasp).',
        (PayloadPart(0.45, 0.30, 0.0, 0.45 * 1.2**2 / 12.0),
         PayloadPart(0.55, 0.975, 0.0, 0.55 * 0.15**2 / 12.0)), slip_travel=(0.90, 0.30)),
}


def payload_by_name(name: str) -> Payload:
    try:
        return PAYLOADS[name]
    except KeyError:
        raise InputError(f'unknown payload {name!r}; choose one of {", ".join(PAYLOADS)}') from None
