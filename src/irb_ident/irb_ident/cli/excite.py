"""irb-excite: run an excitation experiment on the simulated joint offline and write the bag a recording gives;
with --robot, design a whole-arm excitation (--design) or run one on the simulated arm (--trajectory)."""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from irb_bags import whole_bag, write_arm_bag, write_run_bag
from irb_common.outputs import DIRECTORY, FILE, check_output
from irb_ident.arm.design import (
    DesignLimits,
    design_excitation,
    figures,
    single_sine_excitation,
    stderr_progress,
)
from irb_ident.arm.trajectory_file import ExcitationTrajectory, load_trajectory
from irb_ident.excitation import EXCITATIONS, SumOfSines, make_excitation
from irb_ident.simulated_run import nominal_feedforward, run_excitation, track
from irb_model import PAYLOADS, CableTubeOptions, Joint6Plant, Joint6SimConfig, MeasurementOptions, PlantDivergedError
from irb_model.control import PdController
from irb_model.errors import InputError
from irb_model.params import load_joint6_params

DESCRIPTION = """\
Run the thesis's excitation experiment (chapter 3) on the simulated IRB 140 joint 6 without a ROS graph: the
plant tracks the reference under a baseline PD controller (with gravity compensation from --params) and the
measured q, q dot and applied torque are written as a rosbag2 MCAP bag, the same one recorder_node writes from
sim_node. Excitations: 'sine' is a sin(omega t) (thesis Table 3.8); 'multisine' (Schroeder phases) and
'fourier' (finite Fourier series with coefficients chosen for a well-conditioned regressor) are persistently
exciting and are scaled to the sine's envelope: |q| <= a, |q dot| <= a omega, |q ddot| <= a omega^2, unless
--max-velocity / --max-acceleration say otherwise.

The whole arm (docs/excitation.md):
  irb-excite --robot irb140 --design [--harmonics 5 --period 10 --seed 0 ...] --out traj.yaml
      optimises a periodic Fourier series per joint for the condition number of the base regressor within the
      robot's limits (progress line on stderr) and writes the trajectory file;
  irb-excite --trajectory traj.yaml [--robot NAME] --bag DIR [--periods K] [--torque-noise ...]
      runs it on the simulated arm under PD + gravity (as the robot's own controller would) and writes a bag
      with /joint_states of every joint (position, velocity, effort = applied torque); the trajectory file,
      the reference, is copied into the bag directory as excitation.yaml.

Outputs (the bag, the trajectory file) are checked before the work and written under a temporary name, renamed
when complete: a failure leaves nothing, and no folder that blocks a retry."""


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
    p.add_argument('--payload', help='thesis Table 4.1 scenario (default empty); with --robot a payload of its '
                   'description (default none)')
    p.add_argument('--cable', action='store_true', help='cable-tube disturbance (thesis §3.3), default amplitudes')
    p.add_argument('--stribeck', type=float, metavar='KS', help='Stribeck breakaway level [rad/s^2] (>= k1)')
    p.add_argument('--position-noise', type=float, default=0.0, help='white noise on q [rad]')
    p.add_argument('--velocity-noise', type=float, default=0.0, help='white noise on q dot [rad/s]')
    p.add_argument('--position-resolution', type=float, default=0.0, help='encoder quantum of q [rad]')
    p.add_argument('--velocity-resolution', type=float, default=0.0, help='quantum of q dot [rad/s]')
    p.add_argument('--torque-noise', type=float, default=0.0, help='white noise on the applied torque [N m]')
    p.add_argument('--out', type=Path, help='bag directory to create (default bags/excite-<time>); with --design '
                   'the trajectory file (default excitation-<robot>.yaml)')
    arm = p.add_argument_group('whole arm (--robot)')
    arm.add_argument('--robot', help='robot name (irb-robot list) or URDF path; default with --trajectory: its robot')
    arm.add_argument('--design', action='store_true', help='design an excitation and write it to --out')
    arm.add_argument('--trajectory', type=Path, help='trajectory file to run on the simulated arm into --bag')
    arm.add_argument('--bag', type=Path, help='bag directory to create (default bags/excite-<robot>-<time>)')
    arm.add_argument('--period', type=float, default=10.0, help='period of the design [s] (default 10)')
    arm.add_argument('--periods', type=int, help='periods to run (default the file\'s; --design stores it, '
                     'default 5)')
    arm.add_argument('--starts', type=int, default=3, help='random starts of the optimiser (default 3)')
    arm.add_argument('--samples', type=int, default=100, help='grid points per period of the optimisation '
                     '(default 100; the result is checked at --rate)')
    arm.add_argument('--max-iterations', type=int, default=100, help='SLSQP iterations per start (default 100)')
    arm.add_argument('--position-margin', type=float, default=0.1, help='kept from each end of the working '
                     'range [rad] (default 0.1)')
    arm.add_argument('--velocity-fraction', type=float, default=0.8, help='of the speed limits (default 0.8)')
    arm.add_argument('--acceleration-fraction', type=float, default=0.5, help='of effort_i / M_ii(0), the '
                     'acceleration limits (default 0.5)')
    arm.add_argument('--effort-fraction', type=float, default=0.8, help='of the effort limits, for the nominal '
                     'model\'s torque (default 0.8)')
    arm.add_argument('--floor', type=float, default=0.1, help='lowest z of the flange in base_link [m] '
                     '(default 0.1)')
    arm.add_argument('--base-radius', type=float, default=0.3, help='least distance of the flange from the '
                     'base axis [m] (default 0.3)')
    arm.add_argument('--frame', default='flange', help='frame kept above the floor and clear of the base')
    arm.add_argument('--rms-fraction', type=float, default=0.2, help='least RMS speed of every joint, as a fraction '
                     'of its (reduced) speed limit (default 0.2; 0: none)')
    arm.add_argument('--bandwidth', type=float, default=5.0, help='PD bandwidth per joint [Hz] (default 5)')
    arm.add_argument('--damping', type=float, default=1.0, help='PD damping ratio (default 1)')
    arm.add_argument('--feedforward', action='store_true', help='add the nominal model\'s inverse dynamics '
                     '(beyond gravity) at the reference to the PD + gravity torque')
    return p


def measurement(args: argparse.Namespace) -> MeasurementOptions:
    return MeasurementOptions(args.position_noise, args.velocity_noise, args.position_resolution,
                              args.velocity_resolution, args.torque_noise)


def load_arm(robot: str, payload: str | None):  # noqa: ANN201 - Pinocchio loads only in the arm modes
    from irb_model.robots import load_robot
    return load_robot(robot, payload=payload or None)


def design_main(args: argparse.Namespace) -> int:
    """--design: optimise, report, write the trajectory file."""
    if not args.robot:
        raise InputError('--design needs --robot NAME|URDF')
    arm = load_arm(args.robot, args.payload)
    periods = 5 if args.periods is None else args.periods
    if periods < 1 or args.rate <= 0:
        raise InputError('--periods must be >= 1 and --rate > 0')
    out = check_output(args.out or Path(f'excitation-{Path(args.robot).stem}.yaml'), FILE)
    limits = DesignLimits.of_arm(arm, args.position_margin, args.velocity_fraction, args.acceleration_fraction,
                                 args.effort_fraction, args.floor, args.base_radius, args.frame, args.rms_fraction)
    seed = 0 if args.seed is None else args.seed
    print(f'irb-excite: designing {arm.name}: {args.harmonics} harmonics of {1 / args.period:g} Hz, '
          f'{args.starts} starts, seed {seed}', file=sys.stderr)
    design = design_excitation(arm, args.period, args.harmonics, limits, args.samples, args.starts, seed,
                               args.max_iterations, args.rate, progress=stderr_progress)
    trajectory = ExcitationTrajectory.of_design(args.robot, arm, design, periods, args.rate)
    trajectory.save(out)
    f = design.figures
    from irb_model.regressor import BaseParameters, StandardModel
    base = BaseParameters.of(StandardModel(arm))
    sine = figures(base, single_sine_excitation(arm, args.period, limits, check_rate=args.rate))
    print(f'irb-excite: cond {f.cond_scaled:.4g} (base regressor, {base.count} parameters, unit-norm columns; '
          f'{f.cond:.4g} unscaled), log det(W^T W / N) {f.logdet_scaled:.4g} scaled, {f.logdet:.4g} unscaled; '
          f'one sine per joint at {1 / args.period:g} Hz within the same limits: cond {sine.cond_scaled:.3g} '
          f'({sine.cond:.3g} unscaled); {design.iterations} iterations in {design.seconds:.1f} s', file=sys.stderr)
    print(out)
    return 0


def run_main(args: argparse.Namespace) -> int:
    """--trajectory: the simulated arm under PD + gravity tracking the file's trajectory, into a bag."""
    robot = args.robot or load_trajectory(args.trajectory).robot
    arm = load_arm(robot, args.payload)
    trajectory = load_trajectory(args.trajectory, arm, args.rate)
    periods = trajectory.periods if args.periods is None else args.periods
    if periods < 1 or not (args.rate > 0 and args.bandwidth > 0):
        raise InputError('--periods must be >= 1, --rate and --bandwidth > 0')
    out = check_output(args.bag or Path('bags') / time.strftime(f'excite-{Path(robot).stem}-%Y%m%d-%H%M%S'),
                       DIRECTORY)
    from irb_model.arm_plant import ArmPlant
    from irb_model.simulator import PlantSimulator
    t = trajectory.times(args.rate, periods)
    reference = trajectory.sample(t)
    controller = PdController.from_bandwidth(arm, args.bandwidth, args.damping)
    feedforward = None
    if args.feedforward:
        feedforward = nominal_feedforward(arm, reference)
    sim = PlantSimulator(ArmPlant(arm), 1.0 / args.rate, arm.limits['effort'], measurement(args), args.seed,
                         trajectory.start, 0.0)
    print(f'irb-excite: {args.trajectory} on {arm.name}: {periods} x {trajectory.period:g} s at {args.rate:g} Hz, '
          f'PD + gravity at {args.bandwidth:g} Hz{" + feed-forward" if args.feedforward else ""}', file=sys.stderr)
    record = track(sim, t, reference, controller, feedforward,
                   progress=lambda f: print(f'\r  simulating {f:4.0%}', end='', file=sys.stderr))
    print('\r  simulating 100%', file=sys.stderr)
    with whole_bag(out) as temporary:  # the bag and its excitation.yaml, whole or not at all
        write_arm_bag(temporary, record.t, record.q, record.qd, record.u, arm.joint_names)
        shutil.copyfile(args.trajectory, temporary / 'excitation.yaml')
    error = np.max(np.abs(record.q - record.q_ref), axis=0)
    print(f'  max |q - q_d| per joint [rad]: {" ".join(f"{e:.3g}" for e in error)}; '
          f'{sim.saturated_steps} of {len(t) - 1} steps saturated', file=sys.stderr)
    print(out)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    if args.design or args.trajectory or args.robot:
        if args.design == bool(args.trajectory):
            p.error('with --robot give either --design or --trajectory FILE')
        try:
            return design_main(args) if args.design else run_main(args)
        except (InputError, OSError, PlantDivergedError) as error:
            print(f'\nirb-excite: {error}' if args.design else f'irb-excite: {error}', file=sys.stderr)
            return 2
    if args.payload is None:
        args.payload = 'empty'
    elif args.payload not in PAYLOADS:
        p.error(f"argument --payload: invalid choice: '{args.payload}' (choose from "
                f"{', '.join(repr(name) for name in PAYLOADS)})")
    try:
        if not (args.duration > 0 and args.rate > 0 and args.amplitude > 0 and args.omega > 0):
            raise InputError('duration, rate, amplitude and omega must be > 0')
        theta = load_joint6_params(args.params)
        config = Joint6SimConfig(
            params=theta, dt=1.0 / args.rate, effort_limit=args.effort_limit, payload=args.payload,
            stribeck_static_level=args.stribeck, cable=CableTubeOptions() if args.cable else None,
            measurement=MeasurementOptions(args.position_noise, args.velocity_noise, args.position_resolution,
                                           args.velocity_resolution, args.torque_noise), seed=args.seed)
        excitation = build_excitation(args)
        controller = PdController(args.kp, args.kd, args.effort_limit, Joint6Plant(theta))
        out = check_output(args.out or Path('bags') / time.strftime('excite-%Y%m%d-%H%M%S'), DIRECTORY)
        peak_q, peak_qd, peak_qdd = excitation.peaks()
        print(f'irb-excite: {args.excitation} for {args.duration:g} s at {args.rate:g} Hz; reference peaks '
              f'|q| {peak_q:.3f} rad, |q dot| {peak_qd:.3f} rad/s, |q ddot| {peak_qdd:.3f} rad/s^2', file=sys.stderr)
        record = run_excitation(config, excitation.sample, args.duration, controller,
                                progress=lambda f: print(f'\r  simulating {f:4.0%}', end='', file=sys.stderr))
        print('\r  simulating 100%', file=sys.stderr)
        write_run_bag(out, record.t, record.q, record.qd, record.u,
                      reference=(record.q_ref, record.qd_ref, record.qdd_ref))
    except (InputError, OSError, PlantDivergedError) as error:
        print(f'irb-excite: {error}', file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
