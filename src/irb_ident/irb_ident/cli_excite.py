"""irb-excite: run an excitation experiment on the simulated joint offline and write the bag a recording gives."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from irb_ident.bags import BagError, write_run_bag
from irb_ident.excitation import EXCITATIONS, SumOfSines, make_excitation
from irb_ident.experiment import run_excitation
from irb_model import PAYLOADS, CableTubeOptions, Joint6Plant, Joint6SimConfig, MeasurementOptions, PlantDivergedError
from irb_model.control import PdController
from irb_model.params import load_joint6_params

DESCRIPTION = """\
Run the thesis's excitation experiment (chapter 3) on the simulated IRB 140 joint 6 without a ROS graph: the
plant tracks the reference under a baseline PD controller (with gravity compensation from --params) and the
measured q, q dot and applied torque are written as a rosbag2 MCAP bag, the same one recorder_node writes from
sim_node. Excitations: 'sine' is a sin(omega t) (thesis Table 3.8); 'multisine' (Schroeder phases) and
'fourier' (finite Fourier series with coefficients chosen for a well-conditioned regressor) are persistently
exciting and are scaled to the sine's envelope: |q| <= a, |q dot| <= a omega, |q ddot| <= a omega^2, unless
--max-velocity / --max-acceleration say otherwise."""


def build_excitation(args: argparse.Namespace) -> SumOfSines:
    return make_excitation(args.excitation, args.amplitude, args.omega, args.base_omega, args.harmonics,
                           args.max_velocity, args.max_acceleration, args.design_seed)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='irb-excite', description=DESCRIPTION,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--params', type=Path, help='YAML with k1..ku (flat, or as irb-identify --out writes); '
                   'default thesis Table 3.2')
    p.add_argument('--excitation', choices=EXCITATIONS, default='sine')
    p.add_argument('--amplitude', type=float, default=math.pi / 2, help='a [rad] (default pi/2)')
    p.add_argument('--omega', type=float, default=math.pi, help='omega of the sine [rad/s] (default pi)')
    p.add_argument('--base-omega', type=float, default=2 * math.pi / 5,
                   help='fundamental of multisine/fourier [rad/s] (default 2 pi/5: a 5 s period)')
    p.add_argument('--harmonics', type=int, default=5, help='harmonics of multisine/fourier (default 5)')
    p.add_argument('--max-velocity', type=float, help='velocity limit [rad/s] (default a omega)')
    p.add_argument('--max-acceleration', type=float, help='acceleration limit [rad/s^2] (default a omega^2)')
    p.add_argument('--design-seed', type=int, default=0, help='seed of the Fourier coefficient search')
    p.add_argument('--duration', type=float, default=20.0, help='experiment length [s] (default 20)')
    p.add_argument('--rate', type=float, default=1000.0, help='sampling and control rate [Hz] (default 1000)')
    p.add_argument('--seed', type=int, help='seed of noise and cable tube (default: fresh every run)')
    p.add_argument('--kp', type=float, default=400.0, help='PD proportional gain [N m/rad] (default 400)')
    p.add_argument('--kd', type=float, default=40.0, help='PD derivative gain [N m s/rad] (default 40)')
    p.add_argument('--effort-limit', type=float, default=150.0, help='torque saturation [N m] (default 150)')
    p.add_argument('--payload', choices=tuple(PAYLOADS), default='empty', help='thesis Table 4.1 scenario')
    p.add_argument('--cable', action='store_true', help='cable-tube disturbance (thesis §3.3), default amplitudes')
    p.add_argument('--stribeck', type=float, metavar='KS', help='Stribeck breakaway level [rad/s^2] (>= k1)')
    p.add_argument('--position-noise', type=float, default=0.0, help='white noise on q [rad]')
    p.add_argument('--velocity-noise', type=float, default=0.0, help='white noise on q dot [rad/s]')
    p.add_argument('--position-resolution', type=float, default=0.0, help='encoder quantum of q [rad]')
    p.add_argument('--velocity-resolution', type=float, default=0.0, help='quantum of q dot [rad/s]')
    p.add_argument('--torque-noise', type=float, default=0.0, help='white noise on the applied torque [N m]')
    p.add_argument('--out', type=Path, help='bag directory to create (default bags/excite-<time>)')
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if not (args.duration > 0 and args.rate > 0 and args.amplitude > 0 and args.omega > 0):
            raise ValueError('duration, rate, amplitude and omega must be > 0')
        theta = load_joint6_params(args.params)
        config = Joint6SimConfig(
            params=theta, dt=1.0 / args.rate, effort_limit=args.effort_limit, payload=args.payload,
            stribeck_static_level=args.stribeck, cable=CableTubeOptions() if args.cable else None,
            measurement=MeasurementOptions(args.position_noise, args.velocity_noise, args.position_resolution,
                                           args.velocity_resolution, args.torque_noise), seed=args.seed)
        excitation = build_excitation(args)
        controller = PdController(args.kp, args.kd, args.effort_limit, Joint6Plant(theta))
        out = args.out or Path('bags') / time.strftime('excite-%Y%m%d-%H%M%S')
        peak_q, peak_qd, peak_qdd = excitation.peaks()
        print(f'irb-excite: {args.excitation} for {args.duration:g} s at {args.rate:g} Hz; reference peaks '
              f'|q| {peak_q:.3f} rad, |q dot| {peak_qd:.3f} rad/s, |q ddot| {peak_qdd:.3f} rad/s^2', file=sys.stderr)
        record = run_excitation(config, excitation.sample, args.duration, controller,
                                progress=lambda f: print(f'\r  simulating {f:4.0%}', end='', file=sys.stderr))
        print('\r  simulating 100%', file=sys.stderr)
        write_run_bag(out, record.t, record.q, record.qd, record.u,
                      reference=(record.q_ref, record.qd_ref, record.qdd_ref))
    except (ValueError, BagError, OSError, PlantDivergedError) as error:
        print(f'irb-excite: {error}', file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
