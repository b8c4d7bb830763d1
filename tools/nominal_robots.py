"""Write irb_model/config/robots/<name>.yaml: the ABB IRB descriptions with NOMINAL dynamics (docs/robots.md).

Kinematics, working ranges, maximum speeds, catalogue masses and rated payloads are ABB's figures as quoted in
../shared/notes/irb-robots.md. No inertial, drive or friction data of these robots is public, so everything else
is nominal, derived here from these assumptions (never ABB's values; identification exists to find the real ones):

A1 geometry: every body (base, link_1..link_6) is a few solid boxes and cylinders along its span, in the link
   frames of docs/robots.md (parallel to base_link at q = 0, arm along +x, z up); the sizes in GEOMETRY are round
   numbers of plausible proportions chosen here, not measured from drawings.
A2 masses: the catalogue mass is split over all solids in proportion to their volume (one shared effective density;
   the solids are cores smaller than the real hollow castings, of about the same radius of gyration, so it is no
   material density); link masses rounded to 1 g, the base takes the rest, so the masses add up exactly.
A3 inertias: solid box/cylinder formulas about each solid's centre, parallel-axis shifts to the link's centre of
   mass; every body must be physically realisable (pseudo-inertia positive definite), else this script fails.
A4 rated load (for the limits only): the rated payload as a steel cube (7850 kg/m^3) centred at
   (z_tool, 0, -r_radial) in the flange frame (LOAD_OFFSET), near the edge of a typical load diagram.
A5 effort (nominal continuous joint torque) = max(2 x worst static torque, torque to reach the maximum speed in
   T_ACC = 0.4 s at the largest diagonal mass-matrix entry plus the reflected rotor inertia) with the rated load, the
   worst over a pose grid (q2, q3, q5 15 deg, q4 30 deg, q6 45 deg steps, limits included); rounded up, 2 digits.
A6 gear ratio: the motor turns at MOTOR_RPM = 4000 rpm when the joint runs at its maximum speed (nearest integer).
A7 rotor inertia: J = 1e-4 kg m^2 * max(1, T_motor / 1 N m)^0.8, T_motor = effort / gear ratio: an order-of-
   magnitude rule spanning the AC servo motors of such arms (1e-4 kg m^2 up to 1 N m, with brake and resolver,
   about 2e-3 kg m^2 at 45 N m); solved together with A5 (fixed point); two significant digits.
A8 friction (joint side): Coulomb 3 % of the effort, viscous 2 % of the effort at maximum speed, Stribeck
   breakaway 1.3 x Coulomb, Stribeck velocity 0.02 rad/s.
A9 transmission: identity (ABB wrists couple axes 4-6 in the drive train; no public values).
A10 example payloads: rigid bodies made of solids of stated size and mass (payloads()), in the link_6 frame.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

ROOT = Path(__file__).resolve().parent.parent
T_ACC, MOTOR_RPM, STEEL, CAST_IRON = 0.4, 4000.0, 7850.0, 7200.0
NOTES = 'notes: irb-robots.md'
# A1 sizes [m]: base (x, y, height), turret radius r1, shoulder hub (radius, width), upper arm (x, y), elbow hub
# (radius, width), rear housing behind the elbow (length, width, height), forearm radius r4, wrist hub (radius,
# width), wrist neck radius, flange disc (radius, thickness).
GEOMETRY = {
    'irb140': dict(base=(0.345, 0.30, 0.16), r1=0.115, hub2=(0.085, 0.23), arm2=(0.125, 0.105), hub3=(0.08, 0.17),
                   rear=(0.16, 0.15, 0.15), r4=0.05, hub5=(0.045, 0.115), neck=0.04, disc=(0.032, 0.012)),
    'irb1600': dict(base=(0.48, 0.43, 0.22), r1=0.145, hub2=(0.12, 0.31), arm2=(0.17, 0.13), hub3=(0.11, 0.24),
                    rear=(0.24, 0.205, 0.205), r4=0.07, hub5=(0.06, 0.155), neck=0.055, disc=(0.04, 0.015)),
    'irb4600': dict(base=(0.585, 0.54, 0.18), r1=0.20, hub2=(0.145, 0.38), arm2=(0.18, 0.145), hub3=(0.115, 0.27),
                    rear=(0.225, 0.215, 0.35), r4=0.08, hub5=(0.07, 0.18), neck=0.065, disc=(0.0625, 0.02)),
}
LOAD_OFFSET = {'irb140': (0.10, 0.05), 'irb1600': (0.15, 0.075), 'irb4600': (0.20, 0.10)}  # A4 (z_tool, r_radial)
R140 = ((-180, 180), (-90, 110), (-230, 50), (-200, 200), (-115, 115), (-400, 400))  # working ranges [deg]
R1600_12 = ((-180, 180), (-63, 110), (-235, 55), (-200, 200), (-115, 115), (-400, 400))
R1600_145 = ((-180, 180), (-90, 120), (-245, 65), (-200, 200), (-115, 115), (-400, 400))
R4600 = ((-180, 180), (-90, 150), (-180, 75), (-400, 400), (-125, 120), (-400, 400))
MASS_4600 = 'the notes found no authoritative figure (412-435 kg by variant); {} kg chosen'
ROBOTS = {  # name: title, geometry, mass [kg], mass note, payload [kg], dh (d1 a1 a2 a3 d4 d6), ranges, speeds [deg/s]
    'irb140': ('ABB IRB 140 (6 kg / 0.81 m)', 'irb140', 98.0, 'about 98 kg', 6.0,
               (0.352, 0.070, 0.360, 0.0, 0.380, 0.065), R140, (200, 200, 260, 360, 360, 450)),
    'irb1600_6_12': ('ABB IRB 1600-6/1.2 (6 kg / 1.2 m)', 'irb1600', 250.0, 'ABB gives about 250 kg', 6.0,
                     (0.4865, 0.150, 0.475, 0.0, 0.600, 0.065), R1600_12, (150, 160, 170, 320, 400, 460)),
    'irb1600_10_145': ('ABB IRB 1600-10/1.45 (10 kg / 1.45 m)', 'irb1600', 250.0, 'ABB gives about 250 kg', 10.0,
                       (0.4865, 0.150, 0.700, 0.0, 0.600, 0.065), R1600_145, (180, 180, 185, 385, 400, 460)),
    'irb4600_60_205': ('ABB IRB 4600-60/2.05 (60 kg / 2.05 m)', 'irb4600', 425.0, MASS_4600.format(425), 60.0,
                       (0.495, 0.175, 0.900, 0.175, 0.960, 0.135), R4600, (175, 175, 175, 250, 250, 360)),
    'irb4600_40_255': ('ABB IRB 4600-40/2.55 (40 kg / 2.55 m)', 'irb4600', 435.0, MASS_4600.format(435), 40.0,
                       (0.495, 0.175, 1.095, 0.175, 1.270, 0.135), R4600, (175, 175, 175, 250, 250, 360)),
}
Solid = tuple[str, tuple[float, ...], tuple[float, float, float], float]  # kind, sizes, centre, mass


def box(sx: float, sy: float, sz: float, c: tuple[float, float, float], m: float = 0.0) -> Solid:
    return ('box', (sx, sy, sz), c, m)


def cyl(r: float, length: float, axis: str, c: tuple[float, float, float], m: float = 0.0) -> Solid:
    return ('cyl' + axis, (r, length), c, m)


def volume(s: Solid) -> float:
    return float(np.prod(s[1])) if s[0] == 'box' else math.pi * s[1][0] ** 2 * s[1][1]


def own_inertia(s: Solid) -> np.ndarray:
    """Inertia of a uniform axis-aligned box or cylinder about its centre [kg m^2]."""
    m = s[3]
    if s[0] == 'box':
        sx, sy, sz = s[1]
        return np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2]) * m / 12.0
    r, length = s[1]
    d = np.full(3, m * (3 * r**2 + length**2) / 12.0)
    d['xyz'.index(s[0][3])] = m * r**2 / 2.0
    return np.diag(d)


def combine(solids: list[Solid]) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about it (parallel-axis theorem) of a set of solids."""
    mass = sum(s[3] for s in solids)
    com = sum(s[3] * np.array(s[2]) for s in solids) / mass
    inertia = np.zeros((3, 3))
    for s in solids:
        d = np.array(s[2]) - com
        inertia += own_inertia(s) + s[3] * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def bodies(dh: tuple[float, ...], g: dict) -> list[list[Solid]]:
    """A1: the solids of base, link_1..link_6, each in its own frame (the frame rule of docs/robots.md)."""
    d1, a1, a2, a3, d4, d6 = dh
    (bx, by, hb), (rs, ws), (w2, t2), (r3, w3), (lb, wb, hr) = g['base'], g['hub2'], g['arm2'], g['hub3'], g['rear']
    (r5, w5), (rf, tf) = g['hub5'], g['disc']
    return [[box(bx, by, hb, (0, 0, hb / 2))],
            [cyl(g['r1'], d1 - hb, 'z', (0, 0, (hb - d1) / 2)), cyl(rs, ws, 'y', (a1, 0, 0))],
            [box(w2, t2, a2, (0, 0, a2 / 2)), cyl(w2 / 2, t2, 'y', (0, 0, 0)), cyl(w2 / 2, t2, 'y', (0, 0, a2))],
            [cyl(r3, w3, 'y', (0, 0, 0)), box(lb + r3, wb, max(hr, 2 * a3), (-(lb - r3) / 2, 0, a3))],
            [cyl(g['r4'], d4 - r3, 'x', ((d4 + r3) / 2, 0, 0))],
            [cyl(r5, w5, 'y', (0, 0, 0)), cyl(g['neck'], d6, 'x', (d6 / 2, 0, 0))],
            [cyl(rf, tf, 'x', (-tf / 2, 0, 0))]]


def sig(x: float, n: int = 6) -> float:
    return float(f'{x:.{n}g}')


def rigid(mass: float, com: np.ndarray, i: np.ndarray) -> dict:
    """The schema's rigid body: mass (1 g), com and [ixx, iyy, izz, ixy, ixz, iyz] (6 digits, round-off zeroed)."""
    return {'mass': round(mass, 3), 'com': [sig(c) if abs(c) > 1e-12 else 0.0 for c in com],
            'inertia': [sig(v) if abs(v) > 1e-15 else 0.0 for v in (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2],
                                                                      i[1, 2])]}


def matrix(i: list[float]) -> np.ndarray:
    xx, yy, zz, xy, xz, yz = i
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def check_realisable(name: str, body: dict) -> None:
    """A3: mass > 0, inertia positive definite with strict triangle inequalities, pseudo-inertia matrix PD."""
    m, c, ic = body['mass'], np.array(body['com']), matrix(body['inertia'])
    p = np.linalg.eigvalsh(ic)
    io = ic + m * (c @ c * np.eye(3) - np.outer(c, c))
    pseudo = np.block([[np.trace(io) / 2 * np.eye(3) - io, m * c[:, None]], [m * c[None, :], np.array([[m]])]])
    if not (m > 0 and p[0] > 0 and p[0] + p[1] > p[2] and np.linalg.eigvalsh(pseudo)[0] > 0):
        raise SystemExit(f'{name}: not physically realisable: mass {m}, principal moments {p}')


def model_of(dh: tuple[float, ...], links: list[dict], load: dict) -> pin.Model:
    """A pinocchio model by the frame rule, the load added to link_6 (a tool of this script; irb_model is separate)."""
    d1, a1, a2, a3, d4, d6 = dh
    origins = [(0, 0, d1), (a1, 0, 0), (0, 0, a2), (0, 0, a3), (d4, 0, 0), (d6, 0, 0)]
    model, parent = pin.Model(), 0
    for k, (axis, xyz) in enumerate(zip('ZYYXYX', origins, strict=True)):
        joint = getattr(pin, f'JointModelR{axis}')()
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), np.array(xyz, float)), f'joint_{k + 1}')
        for b in [links[k], load][: 1 + (k == 5)]:
            model.appendBodyToJoint(parent, pin.Inertia(b['mass'], np.array(b['com']), matrix(b['inertia'])),
                                    pin.SE3.Identity())
    return model


def worst_case(model: pin.Model, ranges: tuple[tuple[float, float], ...]) -> tuple[np.ndarray, np.ndarray]:
    """A5: largest |static torque| and largest diagonal mass-matrix entry over a grid of q2..q6 (q1 irrelevant)."""
    axes = []
    for (lo, hi), step in zip(ranges[1:], (15, 15, 30, 15, 45), strict=True):
        lo, hi = max(lo, -180), min(hi, 180 - step)  # q4 and q6 matter modulo one turn
        axes.append(np.radians(sorted({lo, hi} | set(range(step * math.ceil(lo / step), hi + 1, step)))))
    poses = np.array([(0.0, *q) for q in itertools.product(*axes)])
    data, g, mjj = model.createData(), np.zeros(6), np.zeros(6)
    for q in poses:
        g = np.maximum(g, np.abs(pin.computeGeneralizedGravity(model, data, q)))
    for q in poses[:: max(1, len(poses) // 20000)]:
        mjj = np.maximum(mjj, np.diag(pin.crba(model, data, q)))
    return g, mjj


def rotor(effort: float, ratio: float) -> float:
    return 1e-4 * max(1.0, effort / ratio) ** 0.8  # A7


def drives(gravity: np.ndarray, mjj: np.ndarray, speeds: np.ndarray) -> list[dict]:
    """A5-A8: effort, gear ratio, rotor inertia and friction of each joint."""
    out = []
    for g, m, v in zip(gravity, mjj, speeds, strict=True):
        ratio, effort = float(round(MOTOR_RPM * 2 * math.pi / 60 / v)), 2 * g
        for _ in range(100):  # A5 with A7: fixed point (the reflected rotor inertia grows with the effort)
            effort = max(2 * g, (m + rotor(effort, ratio) * ratio**2) * v / T_ACC)
        step = 10.0 ** (math.floor(math.log10(effort)) - 1)
        effort = math.ceil(effort / step - 1e-9) * step  # rounded up to two significant digits
        coulomb = sig(0.03 * effort, 3)
        out.append({'effort': sig(effort), 'gear_ratio': ratio, 'rotor_inertia': sig(rotor(effort, ratio), 2),
                    'coulomb': coulomb, 'viscous': sig(0.02 * effort / v, 3),
                    'stribeck_static': sig(1.3 * coulomb, 3), 'stribeck_velocity': 0.02})
    return out


def payloads(name: str, rated: float, offset: tuple[float, float]) -> list[dict]:
    """A4 and A10: the rated load and the example payloads, as rigid bodies in the link_6 (flange) frame."""
    s = (rated / STEEL) ** (1 / 3)
    items = [('rated', f'rated {rated:g} kg, steel cube of side {s:.3f} m centred at x6 = {offset[0]}, z6 = '
              f'-{offset[1]} m (A4: the effort limits)', [box(s, s, s, (offset[0], 0, -offset[1]), rated)])]
    if name == 'irb140':  # payload.py frame: x (lever arm, down at q6 = 0) -> -z6, y -> y6; grasp at x6 = 0.10 m
        grip = box(0.08, 0.09, 0.05, (0.04, 0.01 * 0.0032 / 2.8495, -0.01), 0.8)  # lmx 10 mm, lmy/lmx = k4/k3
        items += [('empty', 'empty gripper: 0.8 kg box 0.08 x 0.09 x 0.05 m, centre 10 mm below the joint-6 axis '
                   '(k3 > 0) and k4/k3 of Table 3.2 to the side', [grip]),
                  ('stick_centre', 'gripper + 1.0 m, 0.25 kg, 25 mm stick held at its centre (x6 = 0.10 m), along z6',
                   [grip, cyl(0.0125, 1.0, 'z', (0.10, 0, 0), 0.25)]),
                  ('stick_top', 'gripper + the stick held 0.25 m from one end, the long end up (+z6 at q6 = 0)',
                   [grip, cyl(0.0125, 1.0, 'z', (0.10, 0, 0.25), 0.25)]),
                  ('broom', 'gripper + broom held 0.30 m from the handle top, brush down: handle 1.2 m, 28 mm, '
                   '0.45 kg; head 0.25 x 0.04 x 0.15 m, 0.55 kg, centre 0.975 m below the grasp',
                   [grip, cyl(0.014, 1.2, 'z', (0.1, 0, -0.3), 0.45), box(0.25, 0.04, 0.15, (0.1, 0, -0.975), 0.55)])]
    elif name.startswith('irb1600'):  # within the rated payload of each variant
        (mg, g), (mp, p) = ((2.0, (0.10, 0.14, 0.09)), (4.0, (0.08, 0.10, 0.064))) if rated < 10 else \
            ((3.0, (0.12, 0.16, 0.10)), (7.0, (0.10, 0.12, 0.075)))
        items.append(('gripper_part', f'{mg:g} kg gripper, box {g[0]} x {g[1]} x {g[2]} m from the flange, holding '
                      f'a {mp:g} kg steel block {p[0]} x {p[1]} x {p[2]} m on the tool axis',
                      [box(*g, (g[0] / 2, 0, 0), mg), box(*p, (g[0] + p[0] / 2, 0, 0), mp)]))
    else:
        m = 50.0 if rated >= 50 else 35.0  # 50 kg exceeds the 40/2.55's rating
        h = m / (CAST_IRON * 0.25 * 0.32)
        items.append(('cast_part', f'{m:g} kg cast-iron part: solid box 0.25 (along x6) x 0.32 x {h:.4f} m at '
                      '7200 kg/m^3, its face 0.05 m from the flange (the gripper not included)',
                      [box(0.25, 0.32, h, (0.175, 0, 0), m)]))
    return [{'name': n, 'description': d, **rigid(*combine(solids))} for n, d, solids in items]


def num(v: float | list[float]) -> str:
    """A float (or a flow list of them) as YAML 1.1 reads it back exactly (PyYAML needs a dot in the mantissa)."""
    if isinstance(v, list):
        return '[' + ', '.join(num(x) for x in v) + ']'
    r = repr(float(v))
    return r.replace('e', '.0e') if 'e' in r and '.' not in r else r


JOINT_NOTES = {'effort': 'N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)',
               'gear_ratio': 'nominal A6 (motor at 4000 rpm at max joint speed)', 'rotor_inertia': 'kg m^2 at the '
               'motor shaft, nominal A7 (servo-motor size rule)', 'coulomb': 'N m, joint side, nominal A8 (3 % of '
               'effort)', 'viscous': 'N m s/rad, joint side, nominal A8 (2 % of effort at max speed)',
               'stribeck_static': 'N m, nominal A8 (1.3 x Coulomb)', 'stribeck_velocity': 'rad/s, nominal A8'}


def to_yaml(r: dict) -> str:
    """The description as commented YAML (schema: docs/robots.md)."""
    out = [f"# {r['title']}: robot description, written by tools/nominal_robots.py; do not edit by",
           '# hand: change the script and rerun it. Where every number comes from: docs/robots.md.',
           '# Kinematics, working ranges, maximum speeds, rated payload (and the catalogue mass, see its comment):',
           f'# ABB, as quoted in {NOTES}.',
           "# Everything else is NOMINAL (assumptions A1-A10 of the script's docstring), not ABB's: no inertial,",
           '# friction or drive data of these robots is public; identification exists to find the real values.',
           f"name: {r['name']}", f"title: {r['title']}",
           "nominal_dynamics: true  # no inertial data is public; the dynamics below are nominal, not ABB's",
           f"catalogue_mass: {num(r['catalogue_mass'])}  # kg, robot without controller: {r['mass_note']} ({NOTES})",
           f"rated_payload: {num(r['rated_payload'])}  # kg, ABB ({NOTES})",
           f'dh:  # m, standard DH, q_DH = q_ABB = ROS-I joint values ({NOTES}, checked against the ROS-I URDFs)']
    out += [f'  {k}: {num(v)}' for k, v in r['dh'].items()]
    out.append(f'joints:  # joint_1 .. joint_6; working ranges and max speeds: ABB product specification ({NOTES})')
    for j in r['joints']:
        out += [f"  - name: {j['name']}", f"    lower_deg: {num(j['lower_deg'])}  # ABB working range",
                f"    upper_deg: {num(j['upper_deg'])}", f"    velocity_deg: {num(j['velocity_deg'])}  # deg/s, ABB"]
        out += [f'    {k}: {num(j[k])}  # {note}' for k, note in JOINT_NOTES.items()]
    if r['name'] == 'irb140':
        out += ['  # Joint 6: thesis Table 3.2 (J = 1/ku = 1.70 kg m^2, m l = k3/ku = 4.84 kg m) cannot be SI for a',
                "  # 6 kg-class wrist (its torque unit was the thesis robot's own); the nominal values here are SI",
                '  # and much smaller. Table 3.2 stays the default of the one-joint thesis model',
                '  # (src/irb_model/config/irb140_joint6_table3_2.yaml).']
    out.append(f"links:  # nominal A1-A3 (solids: docs/robots.md; shared density {r['density']:.0f} kg/m^3); com in "
               'the link frame, inertia [ixx, iyy, izz, ixy, ixz, iyz] about the com, link-frame axes')
    for b in r['links']:
        out += [f"  - name: {b['name']}", f"    mass: {num(b['mass'])}  # kg", f"    com: {num(b['com'])}  # m",
                f"    inertia: {num(b['inertia'])}  # kg m^2"]
    out += [f"base_mass: {num(r['base_mass'])}  # kg, nominal A2: catalogue_mass minus the links' masses",
            '# motor angle = diag(gear_ratio) @ C @ q. ABB wrists do couple axes 4-6 in the drive train, but no',
            '# public values exist, so identity is the nominal choice (docs/robots.md shows a coupled C).',
            'transmission: identity']
    if r['name'].startswith('irb1600'):  # ROS-I's IRB 1600 URDFs place these joints elsewhere on their axes
        half = r['dh']['d4'] / 2
        out += ['# ROS-I places joint_1 at the base origin and joint_4, joint_5 d4/2 apart (abb_irb1600_support);',
                '# the URDF uses these origins, and irb_model.urdf shifts the com of link_1..link_6 (given above',
                '# in the frames of the docs/arm.md rule) so that the bodies stay where they are.',
                'joint_origins:  # m, joint_1..joint_6 in the parent link frame',
                '  - [0.0, 0.0, 0.0]', f"  - [{num(r['dh']['a1'])}, 0.0, {num(r['dh']['d1'])}]",
                f"  - [0.0, 0.0, {num(r['dh']['a2'])}]", f'  - [{num(half)}, 0.0, {num(r["dh"]["a3"])}]',
                f'  - [{num(half)}, 0.0, 0.0]', f"  - [{num(r['dh']['d6'])}, 0.0, 0.0]"]
    out += ['payloads:  # nominal A4, A10: rigid bodies at the flange, com and inertia in the link_6 frame']
    for p in r['payloads']:
        out += [f"  - name: {p['name']}", f"    description: {p['description']!r}", f"    mass: {num(p['mass'])}  # kg",
                f"    com: {num(p['com'])}  # m", f"    inertia: {num(p['inertia'])}  # kg m^2"]
    return '\n'.join(out) + '\n'


def describe(name: str) -> tuple[dict, dict]:
    """The description of one robot (checked), and the figures of the summary."""
    title, geo, mass, note, rated, dh, ranges, speeds = ROBOTS[name]
    solids = bodies(dh, GEOMETRY[geo])
    density = mass / sum(volume(s) for b in solids for s in b)
    links = [{'name': f'link_{k}', **rigid(*combine([(*s[:3], density * volume(s)) for s in b]))}
             for k, b in enumerate(solids[1:], 1)]
    loads = payloads(name, rated, LOAD_OFFSET[geo])
    for b in links + loads:
        check_realisable(f"{name} {b['name']}", b)
    gravity, mjj = worst_case(model_of(dh, links, loads[0]), ranges)
    rows = zip(ranges, speeds, drives(gravity, mjj, np.radians(speeds)), strict=True)
    joints = [{'name': f'joint_{k}', 'lower_deg': float(lo), 'upper_deg': float(hi), 'velocity_deg': float(v), **d}
              for k, ((lo, hi), v, d) in enumerate(rows, 1)]
    r = {'name': name, 'title': title, 'catalogue_mass': mass, 'mass_note': note, 'rated_payload': rated,
         'dh': dict(zip(('d1', 'a1', 'a2', 'a3', 'd4', 'd6'), dh, strict=True)), 'joints': joints, 'links': links,
         'base_mass': round(mass - sum(b['mass'] for b in links), 3), 'density': density, 'payloads': loads}
    return r, {'static': gravity, 'M_jj': mjj}


def main() -> None:
    """Write the five files (deterministic) and print the summary."""
    (ROOT / 'src' / 'irb_model' / 'config' / 'robots').mkdir(parents=True, exist_ok=True)
    print(f"{'robot':16} {'mass check [kg]':>24} {'':7}" + ''.join(f'{f"j{k}":>9}' for k in range(1, 7)))
    for name in ROBOTS:
        r, s = describe(name)
        text, total = to_yaml(r), r['base_mass'] + sum(b['mass'] for b in r['links'])
        back = yaml.safe_load(text)
        back.pop('joint_origins', None)  # written from dh (the IRB 1600's ROS-I placement), not part of r
        assert back == {**{k: v for k, v in r.items() if k not in ('mass_note', 'density')},
                        'nominal_dynamics': True, 'transmission': 'identity'}, f'{name}: the YAML does not read back'
        assert abs(total - r['catalogue_mass']) < 1e-9, f'{name}: the masses do not add up'
        (ROOT / 'src' / 'irb_model' / 'config' / 'robots' / f'{name}.yaml').write_text(text)
        shares = ' '.join(f"{100 * m / total:.0f}" for m in [r['base_mass']] + [b['mass'] for b in r['links']])
        cols = ('effort', 'gear_ratio', 'rotor_inertia')
        rows = [s['static'], s['M_jj'], *([j[k] for j in r['joints']] for k in cols)]
        lefts = (f"{total:.3f} = {r['catalogue_mass']:.1f}", f'% {shares}', '', '', '')
        for k, (label, left, vals) in enumerate(zip(('static', 'M_jj', 'effort', 'ratio', 'rotor'), lefts, rows,
                                                    strict=True)):
            cells = ''.join(f'{x if abs(x) > 1e-12 else 0:9.4g}' for x in vals)
            print(f"{name if k == 0 else '':16} {left:>24} {label:7}{cells}")
    print('mass: base + links = catalogue; %: base, link_1..6 shares. static: worst |gravity torque| [N m], rated '
          'load; M_jj: largest rigid diagonal mass-matrix entry [kg m^2]; effort [N m]; rotor [kg m^2].\n'
          'Every link and payload passed the realisability check (pseudo-inertia positive definite).')


if __name__ == '__main__':
    main()
