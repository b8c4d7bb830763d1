"""The work ABB arms do, in simulation: a pick-and-place cycle and grinding a cast part's edge, each run under
the passivity-based law and the baselines (ROS-free; `irb-experiments --arm` runs them and writes the table).

Pick and place (per robot: CYCLES): from home (tool pointing down) a joint move to above the pick, a straight
line down, grip (the payload attaches at the flange: the plant's model and the controller's load data change at
that instant), a line up, a joint move to above the place, a line down, release (it detaches), a line up, and a
joint move home. The grasp holds the payload by friction up to `hold_force` [N] (irb_model.grasp: the force on
the payload |m (a_c - g)|); beyond it the payload is lost and the plant drops it.

Grinding: the arm carries the grinder (its load data known to the controller), moves to above the edge, lines
down onto it, grinds along a straight line of `grind_length` m, lifts and returns. While in contact (from the
end of the line down to the start of the lift, ramped on and off over RAMP s) the process acts at the tool as a
force in base_link axes: the normal force F_n pushing the tool off the part (+z), the tangential force mu F_n
against the tool's velocity (mu = GRINDING_FRICTION) and burrs: Poisson impulses (BURR_RATE per s, BURR_TIME s
long, of uniform random size up to F_n, against the motion and off the part).

Both plans are sampled once (irb_model.cartesian) and slowed by the limiter (irb_model.limits: speed, effort with
the heaviest load of the cycle, and the grasp's force) before they are run.

Controllers (`CONTROLLERS`), all with one feedback per robot: PBRC lambda1 = lambda2 = K = omega = 2 pi
`bandwidth` (eq. 4.4-4.6: the error dynamics linearised about the reference, q~'' + 2 omega q~' + omega^2 q~ = 0,
a double pole at -omega), computed torque with kp = K lambda1, kd = K + lambda2 (the same error dynamics), PD +
gravity with the gains of the linearised PBRC law (kp = K lambda1 M_ii(0), kd = (K + lambda2) M_ii(0)), and PD +
gravity as stiff as the noise and the sampling allow (`stiff_pd_bandwidth`): the highest bandwidth of the sweep
`STIFF_PD_BANDWIDTHS` that keeps omega dt within the rule of a sampled loop (bandwidth <= 1/20 of 1 kHz) and the
torque the sensor noise makes, sqrt((kp s_q)^2 + (kd s_v)^2), within 5 % of every joint's limit (the sweep's
errors are reported beside it). The PBRC variants: the identified model, the true one, every
standard parameter +-20 % (without and with the robust term, rho = 0.25 |theta_hat|: |theta - theta_hat| =
0.2 |theta| <= 0.25 |theta_hat|), and the adaptive law started from -20 %.

Metrics during motion (the reference moving): the tool's position error |p(q) - p(q_d)| (max and RMS, mm), the
joint errors, the torque peak against the limits, and whether the payload stayed held.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from irb_control.baselines import ComputedTorqueController, PdGravityController
from irb_control.closed_loop import ClosedLoopRun, run_closed_loop
from irb_control.pbrc import ArmPbrcModel, PassivityBasedController, PbrcGains
from irb_model.arm import ArmModel, LoadData
from irb_model.arm_plant import ArmPlant
from irb_model.cartesian import Dwell, JointMove, LinearMove, MotionPlan, inverse_kinematics, plan_motion
from irb_model.control import PdController
from irb_model.errors import InputError
from irb_model.grasp import GraspOptions, flange_load_force
from irb_model.limits import MotionLimitSet, TimeScaling, time_scaling
from irb_model.regressor import StandardModel
from irb_model.robots import description_payloads, load_robot, robot_description
from irb_model.simulator import MeasurementOptions, PlantSimulator
from irb_model.trajectories import TimeScaled

DT = 1e-3  # s, the 1 kHz loop
# The simulator's noise of the chapter-4 experiments (irb_control.cli_experiments.TRUE_PLANT), per joint.
NOISE = MeasurementOptions(position_noise_std=1e-5, velocity_noise_std=1e-3, position_resolution=1e-6,
                           torque_noise_std=0.05)
GRINDING_FRICTION = 0.5  # tangential / normal grinding force (0.3-0.6 for grinding wheels on cast iron)
BURR_RATE = 10.0  # burrs per second of grinding
BURR_TIME = 0.005  # s, one burr's impulse
RAMP = 0.05  # s, contact force ramp on and off
STIFF_PD_BANDWIDTHS = (5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0)  # Hz, the sweep
SAMPLING_RULE = 20.0  # a sampled loop's bandwidth at most the sampling rate / 20 (omega dt <= 0.31)
NOISE_TORQUE_SHARE = 0.05  # the sensor noise may move each joint's torque by at most 5 % of its limit (std)
MOVING = 1e-4  # rad/s: the reference moves where some joint's q_d' exceeds this
CYCLE_KINDS = ('pick_and_place', 'grinding')


@dataclass(frozen=True)
class RobotCycles:
    """What a robot's two cycles are. Poses: the arm reaching out (q2, q3) with the tool pointing down
    (q5 = pi/2 - q2 - q3), at joint_1 = -/+ `swing` for pick and place."""

    robot: str  # a robot description (irb-robot list)
    reach: tuple[float, float]  # q2, q3 [rad] of the working poses
    swing: float  # rad
    line: float  # m, the straight approach / depart lines
    part: LoadData | str  # the pick-and-place payload (load data, or a payload of the description)
    hold_force: float  # N, the grasp's static capacity
    grinder: LoadData  # carried while grinding
    normal_force: float  # N
    grind_length: float  # m
    grind_time: float  # s
    bandwidth: float  # Hz, the feedback of PBRC, computed torque and the equal-gain PD (module docstring)
    time_scale: float = 1.0  # the cycle's move times relative to the IRB 140's

    def payload(self) -> LoadData:
        if isinstance(self.part, LoadData):
            return self.part
        return description_payloads(robot_description(self.robot))[self.part]


def _cube(mass: float, side: float, distance: float) -> LoadData:
    """A solid cube of `mass` kg and `side` m centred `distance` m out along the flange's x axis (its normal)."""
    inertia = mass * side * side / 6.0
    return LoadData(mass, (distance, 0.0, 0.0), (inertia, inertia, inertia, 0.0, 0.0, 0.0))


CYCLES = {
    'irb140': RobotCycles('irb140', (0.4, 0.2), 0.6, 0.10, _cube(5.0, 0.1, 0.1), 120.0,
                          _cube(2.0, 0.08, 0.08), 20.0, 0.2, 3.0, 15.0),
    'irb1600': RobotCycles('irb1600_10_145', (0.4, 0.2), 0.6, 0.15, 'gripper_part', 250.0,
                           _cube(5.0, 0.12, 0.1), 50.0, 0.3, 4.0, 15.0, 1.2),
    'irb4600': RobotCycles('irb4600_60_205', (0.4, 0.2), 0.6, 0.20, 'cast_part', 1200.0,
                           _cube(15.0, 0.15, 0.12), 100.0, 0.4, 5.0, 15.0, 1.5),
}


@dataclass(frozen=True)
class ProcessForce:
    """The grinding force of the module docstring over [start, end] s of the cycle, burrs drawn with `seed`."""

    start: float
    end: float
    normal_force: float
    burr_times: np.ndarray = field(default_factory=lambda: np.empty(0))
    burr_sizes: np.ndarray = field(default_factory=lambda: np.empty(0))

    @classmethod
    def drawn(cls, start: float, end: float, normal_force: float, seed: int) -> ProcessForce:
        rng = np.random.default_rng(seed)
        count = rng.poisson(BURR_RATE * (end - start))
        return cls(start, end, normal_force, np.sort(rng.uniform(start, end, count)),
                   rng.uniform(0.0, normal_force, count))

    def force(self, t: float, tool_velocity: np.ndarray) -> np.ndarray:
        """[N] in base_link axes at the tool, for the tool's velocity [m/s]."""
        if not self.start <= t <= self.end:
            return np.zeros(3)
        contact = min(1.0, (t - self.start) / RAMP, (self.end - t) / RAMP)
        speed = float(np.linalg.norm(tool_velocity[:2]))
        direction = tool_velocity[:2] / speed if speed > 1e-9 else np.zeros(2)
        burr = float(np.sum(self.burr_sizes[(self.burr_times <= t) & (t < self.burr_times + BURR_TIME)]))
        normal = contact * self.normal_force + burr
        tangential = -(contact * GRINDING_FRICTION * self.normal_force + burr) * math.tanh(speed / 1e-3) * direction
        return np.array([tangential[0], tangential[1], normal])


@dataclass(frozen=True)
class Cycle:
    """A planned, time-scaled cycle: the reference, the load changes [(t, carried load or None)], the process
    force (grinding) and the load carried throughout (the grinder)."""

    robot: str
    kind: str
    plan: MotionPlan
    scaling: TimeScaling
    events: tuple[tuple[float, LoadData | None], ...]
    tool: LoadData | None
    process: ProcessForce | None
    hold_force: float
    payload: LoadData | None

    @property
    def reference(self) -> TimeScaled:
        return TimeScaled(self.plan.reference, self.scaling.factor)

    @property
    def duration(self) -> float:
        return self.plan.duration * self.scaling.factor + 0.5  # and half a second at the final pose

    def time(self, label: str, end: bool = False) -> float:
        """When a segment of the plan starts (or ends), in the scaled cycle [s]."""
        segment = self.plan.segment(label)
        return (segment.end if end else segment.start) * self.scaling.factor


def _combined(first: LoadData | None, second: LoadData | None) -> LoadData | None:
    """Two rigid bodies at the flange as one (for the limiter's heaviest case)."""
    bodies = [b for b in (first, second) if b is not None]
    if len(bodies) < 2:
        return bodies[0] if bodies else None
    total = bodies[0].spatial_inertia() + bodies[1].spatial_inertia()
    rotational = total.inertia
    return LoadData(total.mass, tuple(total.lever), (rotational[0, 0], rotational[1, 1], rotational[2, 2],
                                                      rotational[0, 1], rotational[0, 2], rotational[1, 2]))


def working_pose(settings: RobotCycles, swing: float) -> np.ndarray:
    q2, q3 = settings.reach
    return np.array([swing, q2, q3, 0.0, math.pi / 2 - q2 - q3, 0.0])


HOME = np.array([0.0, 0.0, 0.0, 0.0, math.pi / 2, 0.0])


def build_cycle(name: str, kind: str, arm: ArmModel | None = None, seed: int = 0) -> Cycle:
    """The planned, limited cycle `kind` (CYCLE_KINDS) of robot `name` (CYCLES)."""
    if name not in CYCLES:
        raise InputError(f'unknown robot {name!r} for the cycles; choose one of {", ".join(CYCLES)}')
    if kind not in CYCLE_KINDS:
        raise InputError(f'unknown cycle {kind!r}; choose one of {", ".join(CYCLE_KINDS)}')
    settings = CYCLES[name]
    arm = arm or load_robot(settings.robot)
    c, down, up = settings.time_scale, (0.0, 0.0, -settings.line), (0.0, 0.0, settings.line)
    process, tool, payload = None, None, None
    if kind == 'pick_and_place':
        payload = settings.payload()
        segments = [JointMove(tuple(working_pose(settings, -settings.swing)), 1.5 * c, 'approach'),
                    LinearMove(down, 1.0 * c, 'down'), Dwell(0.3, 'grip'), LinearMove(up, 1.0 * c, 'lift'),
                    JointMove(tuple(working_pose(settings, settings.swing)), 2.0 * c, 'transfer'),
                    LinearMove(down, 1.0 * c, 'place'), Dwell(0.3, 'release'), LinearMove(up, 1.0 * c, 'depart'),
                    JointMove(tuple(HOME), 1.5 * c, 'return')]
        heaviest = payload
    else:
        tool = settings.grinder
        middle = working_pose(settings, 0.0)
        pose = arm.forward_kinematics(middle)
        pose[1, 3] -= settings.grind_length / 2
        pose[2, 3] += 0.02
        start = inverse_kinematics(arm, pose, middle)
        segments = [JointMove(tuple(start), 1.5 * c, 'approach'), LinearMove((0.0, 0.0, -0.02), 0.5, 'contact'),
                    LinearMove((0.0, settings.grind_length, 0.0), settings.grind_time, 'grind'),
                    LinearMove((0.0, 0.0, 0.02), 0.5, 'lift'), JointMove(tuple(HOME), 1.5 * c, 'return')]
        heaviest = tool
    plan = plan_motion(arm, HOME, segments)
    limits = MotionLimitSet(velocity=arm.limits['velocity'], effort_limit=arm.limits['effort'], model=arm,
                            payload=heaviest, utilisation=0.8,
                            grasp=GraspOptions(settings.hold_force, settings.hold_force)
                            if payload is not None else None)
    scaling = time_scaling(plan.reference.sample, plan.times, limits)
    events: list[tuple[float, LoadData | None]] = []
    cycle = Cycle(name, kind, plan, scaling, (), tool, None, settings.hold_force, payload)
    if kind == 'pick_and_place':
        events = [(cycle.time('grip'), payload), (cycle.time('release'), None)]
    else:
        process = ProcessForce.drawn(cycle.time('contact', end=True), cycle.time('lift'), settings.normal_force,
                                     seed)
    return replace(cycle, events=tuple(events), process=process)


# -- controllers -------------------------------------------------------------------------------------------------
CONTROLLERS = ('pbrc-identified', 'pbrc-true', 'pbrc+20%', 'pbrc-20%', 'pbrc+20%-robust', 'pbrc-20%-robust',
               'pbrc-adaptive', 'computed-torque', 'pd-equal', 'pd-stiff')


def scaled(arm: ArmModel, factor: float) -> ArmModel:
    """The arm with every standard parameter (inertial and drive) times `factor`."""
    standard = StandardModel(arm)
    return standard.arm_with(standard.values() * factor)


def noise_torque(kp: np.ndarray, kd: np.ndarray, measurement: MeasurementOptions = NOISE) -> np.ndarray:
    """The torque std [N m] per joint that white position / velocity noise (and quantization, step^2/12) makes
    through the gains kp [N m/rad], kd [N m s/rad]."""
    position = math.sqrt(measurement.position_noise_std**2 + measurement.position_resolution**2 / 12.0)
    velocity = math.sqrt(measurement.velocity_noise_std**2 + measurement.velocity_resolution**2 / 12.0)
    return np.sqrt((kp * position) ** 2 + (kd * velocity) ** 2)


def stiff_pd_bandwidth(arm: ArmModel, measurement: MeasurementOptions = NOISE, dt: float = DT) -> float:
    """The stiffest PD + gravity the module docstring allows [Hz] (InputError when not even the first does)."""
    allowed = [f for f in STIFF_PD_BANDWIDTHS if f <= 1.0 / (SAMPLING_RULE * dt) and np.all(
        noise_torque(*_pd_gains(arm, f), measurement) <= NOISE_TORQUE_SHARE * arm.limits['effort'])]
    if not allowed:
        raise InputError(f'{arm.name}: no PD bandwidth of {STIFF_PD_BANDWIDTHS} keeps the noise torque within '
                         f'{NOISE_TORQUE_SHARE:.0%} of the limits')
    return max(allowed)


def _pd_gains(arm: ArmModel, bandwidth: float) -> tuple[np.ndarray, np.ndarray]:
    """kp = M_ii(0) omega^2, kd = 2 omega M_ii(0) (PdController.from_bandwidth, critically damped)."""
    pd = PdController.from_bandwidth(arm, bandwidth)
    return pd.kp, pd.kd


def robust_epsilon(model: ArmModel, gains: PbrcGains, rho: float, cycle: Cycle, samples: int = 200) -> float:
    """epsilon of eq. 2.80 such that inside the boundary layer the robust term, -(rho/epsilon) Y Y^T r, adds at most
    the law's own damping K' r on any joint: epsilon = rho max_i (Y Y^T)_ii / K'_i over the cycle's reference
    (Y at q_d, q_d', q_d'', q_d'). A smaller epsilon makes the sampled loop chatter on the sensor noise in r."""
    law = ArmPbrcModel(model)
    k_torque = np.broadcast_to(np.asarray(gains.K, dtype=float), (model.n,)) * law.inertia
    times = np.linspace(0.0, cycle.plan.duration * cycle.scaling.factor, samples)
    worst = 0.0
    for q, qd, qdd in zip(*cycle.reference.sample(times), strict=True):
        y = law.regressor(q, qd, qdd, qd)
        worst = max(worst, float(np.max(np.sum(y * y, axis=1) / k_torque)))
    return rho * worst


def pbrc_gains(bandwidth: float, rho: float = 0.0, epsilon: float = 0.01, adaptation: float = 0.0) -> PbrcGains:
    omega = 2.0 * math.pi * bandwidth
    return PbrcGains(omega, omega, omega, rho=rho, epsilon=epsilon, adaptation=adaptation)


@dataclass(frozen=True)
class ControllerFactory:
    """Builds a controller for a model of the arm carrying `load` (what the controller knows is carried)."""

    name: str
    build: Callable[[ArmModel], object]
    model: ArmModel  # the controller's arm model, empty
    note: str = ''

    def make(self, load: LoadData | None) -> object:
        return self.build(self.model.with_payload(load))


def controller_factory(name: str, cycle: Cycle, true_arm: ArmModel, identified_arm: ArmModel,
                       stiff_bandwidth: float | None = None) -> ControllerFactory:
    """The controller `name` (CONTROLLERS) for `cycle` (module docstring)."""
    settings = CYCLES[cycle.robot]
    limit = true_arm.limits['effort']
    omega = 2.0 * math.pi * settings.bandwidth
    if name.startswith('pbrc'):
        model, rho = identified_arm, 0.0
        if name == 'pbrc-true':
            model = true_arm
        elif name.startswith('pbrc+20%') or name.startswith('pbrc-20%') or name == 'pbrc-adaptive':
            model = scaled(true_arm, 0.8 if '-20%' in name or name == 'pbrc-adaptive' else 1.2)
        gains = pbrc_gains(settings.bandwidth, adaptation=1.0 if name == 'pbrc-adaptive' else 0.0)
        if name.endswith('-robust'):
            rho = 0.25 * float(np.linalg.norm(ArmPbrcModel(model).theta0))
            gains = replace(gains, rho=rho, epsilon=robust_epsilon(model, gains, rho, cycle))
        inertia = ArmPbrcModel(model).inertia  # K' from the empty arm, kept when the load changes

        def build(arm: ArmModel) -> PassivityBasedController:
            controller = PassivityBasedController(ArmPbrcModel(arm), gains, limit)
            controller.k_torque = gains.K * inertia
            return controller
        return ControllerFactory(name, build, model, f'rho {rho:.3g}, epsilon {gains.epsilon:.3g}' if rho else '')
    if name == 'computed-torque':
        return ControllerFactory(name, lambda arm: ComputedTorqueController(arm, omega * omega, 2.0 * omega, limit),
                                 identified_arm)
    inertia = np.diag(identified_arm.mass_matrix(np.zeros(identified_arm.n)))
    if name == 'pd-equal':
        kp, kd, note = omega * omega * inertia, 2.0 * omega * inertia, f'{settings.bandwidth:g} Hz (the PBRC feedback)'
    elif name == 'pd-stiff':
        bandwidth = stiff_pd_bandwidth(identified_arm) if stiff_bandwidth is None else stiff_bandwidth
        (kp, kd), note = _pd_gains(identified_arm, bandwidth), f'{bandwidth:g} Hz'
    else:
        raise InputError(f'unknown controller {name!r}; choose one of {", ".join(CONTROLLERS)}')
    return ControllerFactory(name, lambda arm: PdGravityController(PdController(kp, kd, limit, arm)),
                             identified_arm, note)


def lyapunov_bound(k_torque: np.ndarray, lambda1: float, disturbances: np.ndarray, mass_matrices: np.ndarray
                   ) -> np.ndarray:
    """The bound on |q~_i| of the PBRC loop with lambda2 = lambda1 under a torque disturbance d(t) (the model's
    error Y (theta - theta_hat), a load it does not know): M r' + C r + K' r = d, so V = 1/2 r^T M r has
    V' = -r^T K' r + r^T d (dM/dt - 2C skew). With rho = K'^(1/2) r, N = K'^(-1/2) M K'^(-1/2) (eigenvalues in
    [n_min, n_max] along the path) and D = max |K'^(-1/2) d|, V falls whenever |rho| > D, so from r(0) = 0
    |rho| <= sqrt(n_max / n_min) D, and q~' + lambda1 q~ = r gives |q~_i| <= sqrt(n_max / n_min) D / (sqrt(K'_i)
    lambda1). disturbances (N, n) [N m] and mass_matrices (N, n, n) [kg m^2] at samples of the motion."""
    weight = 1.0 / np.sqrt(k_torque)
    worst = float(np.max(np.linalg.norm(disturbances * weight, axis=1)))
    eigenvalues = np.linalg.eigvalsh(weight[None, :, None] * mass_matrices * weight[None, None, :])
    return math.sqrt(eigenvalues[:, -1].max() / eigenvalues[:, 0].min()) * worst / (np.sqrt(k_torque) * lambda1)


# -- running and measuring ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CycleResult:
    robot: str
    kind: str
    controller: str
    note: str
    max_path_error: float  # m, the tool during motion
    rms_path_error: float  # m
    max_joint_error: float  # rad, during motion
    torque_ratio: float  # max |u_j| / limit_j
    lost_at: float | None  # s, the payload lost (None: held, or none carried)
    run: ClosedLoopRun = field(repr=False)
    path_error: np.ndarray = field(repr=False)  # m, per step
    moving: np.ndarray = field(repr=False)  # per step


def run_cycle(cycle: Cycle, factory: ControllerFactory, true_arm: ArmModel, seed: int = 1,
              measurement: MeasurementOptions = NOISE) -> CycleResult:
    """The cycle on the simulated arm `true_arm` (Stribeck friction and all) under `factory`'s controller."""
    plant = ArmPlant(true_arm)
    plant.attach(cycle.tool)
    reference = cycle.reference
    start = reference(0.0)[0]
    sim = PlantSimulator(plant, DT, true_arm.limits['effort'], measurement, seed, start, 0.0)
    events = list(cycle.events)
    state = {'lost_at': None, 'carried': None, 'velocity': sim.velocity.copy()}

    def hook(k: int, t: float, sim: PlantSimulator, controller: object) -> object:
        carried = state['carried']
        if carried is not None and k > 0:  # did the grasp hold over the last step?
            acceleration = (sim.velocity - state['velocity']) / DT
            force = flange_load_force(plant.arm, carried, sim.position, sim.velocity, acceleration)[0]
            if np.linalg.norm(force) > cycle.hold_force:
                state['lost_at'], state['carried'] = t, None
                plant.attach(cycle.tool)
        state['velocity'] = sim.velocity.copy()
        while events and events[0][0] <= t:
            _, load = events.pop(0)
            state['carried'] = load
            plant.attach(_combined(cycle.tool, load))
            controller = factory.make(_combined(cycle.tool, load))  # the load data change
        if cycle.process is not None:
            jacobian = true_arm.jacobian(sim.position)  # same kinematics as the plant's
            plant.tool_force = cycle.process.force(t, jacobian[:3] @ sim.velocity)
        return controller

    run = run_closed_loop(sim, factory.make(cycle.tool), reference, cycle.duration, hook=hook)
    moving = np.any(np.abs(reference.sample(run.t)[1]) > MOVING, axis=1)
    path_error = np.array([np.linalg.norm(true_arm.forward_kinematics(a)[:3, 3] - true_arm.forward_kinematics(b)[:3, 3])
                           for a, b in zip(run.q, run.q_d, strict=True)])
    joint_error = np.abs(run.error[moving])
    return CycleResult(cycle.robot, cycle.kind, factory.name, factory.note, float(np.max(path_error[moving])),
                       float(np.sqrt(np.mean(path_error[moving] ** 2))), float(np.max(joint_error)),
                       float(np.max(np.abs(run.torque) / true_arm.limits['effort'])), state['lost_at'], run,
                       path_error, moving)
