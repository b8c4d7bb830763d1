"""A sampled plant: ZOH torque in, RK4 in between, noisy quantized measurements out.

This is what `sim_node` wraps and what offline experiments run without a ROS graph.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from irb_model.control import clamp
from irb_model.errors import InputError
from irb_model.grasp import GraspedPayloadPlant, GraspOptions
from irb_model.integrator import Plant, rk4_step
from irb_model.joint6 import CableTubeDisturbance, CableTubeOptions, Joint6Plant, StribeckFriction
from irb_model.params import Joint6Params
from irb_model.payload import apply_payload, payload_by_name


class PlantDivergedError(RuntimeError):
    """The integrated state became non-finite (bad parameters or an unstable step size)."""


@dataclass(frozen=True)
class MeasurementOptions:
    """Sensor and actuator imperfections, all off by default.

    position_noise_std [rad] and velocity_noise_std [rad/s]: white Gaussian noise on measured q and q';
    position_resolution [rad] and velocity_resolution [rad/s]: quantization step (encoder), 0 = none;
    torque_noise_std [N m]: white noise added to the applied torque, held over each step (it enters the
    dynamics; the reported effort stays the commanded, saturated torque, as a drive reports its set-point).
    """

    position_noise_std: float = 0.0
    velocity_noise_std: float = 0.0
    position_resolution: float = 0.0
    velocity_resolution: float = 0.0
    torque_noise_std: float = 0.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f'{name} must be finite and >= 0, got {value!r}')


class _GaussianStream:
    """Standard normal draws in blocks (a per-step rng call costs more than the whole RK4 step)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._buffer: list[float] = []
        self._block = np.empty(0)
        self._used = 0

    def refill(self, n: int) -> None:
        """A new block of 4096 draws of n (next_array when the block is used up; the compiled step's caller)."""
        self._block, self._used = self._rng.standard_normal(4096 * n), 0

    def next(self) -> float:
        if not self._buffer:
            self._buffer = self._rng.standard_normal(4096).tolist()
        return self._buffer.pop()

    def next_array(self, n: int) -> np.ndarray:
        """n draws at once (the n-joint path; its own block, so the one-joint sequence is unchanged)."""
        if self._used + n > len(self._block):
            self.refill(n)
        self._used += n
        return self._block[self._used - n:self._used]


_SIM_STEP: list = []


def _compiled_sim_step():  # noqa: ANN202 - a numba dispatcher
    """irb_model.arm_kernels.sim_step, imported on first use (numba's import costs a process about a second)."""
    if not _SIM_STEP:
        from irb_model.arm_kernels import sim_step

        _SIM_STEP.append(sim_step)
    return _SIM_STEP[0]


def _quantize(value: float, resolution: float) -> float:
    return round(value / resolution) * resolution if resolution > 0.0 else value


class PlantSimulator:
    """Steps a `Plant` of n joints at a fixed dt; the torque is saturated to +-effort_limit (a number, or one per
    joint) and held over the step. One joint keeps floats (the fast scalar path of the joint-6 model); n joints
    use numpy arrays for q, q', the torque and the measurements, with the same noise model per joint."""

    def __init__(self, plant: Plant, dt: float, effort_limit: float | np.ndarray = math.inf,
                 measurement: MeasurementOptions | None = None, seed: int | None = None,
                 initial_position: float | np.ndarray = 0.0, initial_velocity: float | np.ndarray = 0.0) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise InputError(f'step dt must be finite and > 0 s, got {dt!r}')
        self.n = len(plant.joint_names)
        self.scalar = self.n == 1
        limit = np.broadcast_to(np.asarray(effort_limit, dtype=float), (self.n,))
        if not np.all(limit > 0.0):
            raise InputError(f'effort_limit must be > 0 N m, got {effort_limit!r}')
        start = [np.broadcast_to(np.asarray(x, dtype=float), (self.n,)).copy()
                 for x in (initial_position, initial_velocity)]
        if not all(np.all(np.isfinite(x)) for x in start):
            raise InputError('initial position and velocity must be finite')
        self.plant = plant
        self._compiled = getattr(plant, 'rk4', None)  # a plant's own compiled RK4 step (ArmPlant.rk4), else None
        # ... and its arguments of the compiled step-and-measure (ArmPlant.compiled_arguments; n joints only)
        self._fused = None if self.scalar else getattr(plant, 'compiled_arguments', None)
        self._imperfections_of: MeasurementOptions | None = None
        self._imperfections_cached: tuple[np.ndarray, int, int] = (np.zeros(5), 0, 0)
        self.dt = float(dt)
        self.effort_limit = float(limit[0]) if self.scalar else limit.copy()
        self.measurement = measurement or MeasurementOptions()
        streams = np.random.SeedSequence(seed).spawn(2)
        self._sensor_noise = _GaussianStream(np.random.default_rng(streams[0]))
        self._torque_noise = _GaussianStream(np.random.default_rng(streams[1]))
        if self.scalar:
            self.position, self.velocity = float(start[0][0]), float(start[1][0])
            self.applied_effort = 0.0
        else:
            self.position, self.velocity = start
            self.applied_effort = np.zeros(self.n)
        self.steps = 0
        self.saturated_steps = 0

    @property
    def time(self) -> float:
        """Simulated time [s]; steps * dt, so it does not drift."""
        return self.steps * self.dt

    def saturate(self, torque: float | np.ndarray) -> float | np.ndarray:
        if self.scalar:
            return clamp(torque, self.effort_limit)
        return np.clip(np.asarray(torque, dtype=float), -self.effort_limit, self.effort_limit)

    def _noise(self, stream: _GaussianStream, std: float) -> float | np.ndarray:
        if self.scalar:
            return std * stream.next()
        return std * stream.next_array(self.n)

    def step(self, torque: float | np.ndarray) -> None:
        """Advance one dt with `torque` [N m] (finite; one per joint) held constant (zero-order hold)."""
        applied = self.saturate(torque)
        if (applied != torque) if self.scalar else np.any(applied != torque):
            self.saturated_steps += 1
        self.applied_effort = applied
        if self.measurement.torque_noise_std > 0.0:
            applied = applied + self._noise(self._torque_noise, self.measurement.torque_noise_std)
        self.plant.advance(self.dt, self.position, self.velocity, applied)
        try:
            compiled = self._compiled and self._compiled(self.position, self.velocity, applied, self.dt)
            q, qd = compiled or rk4_step(self.plant.acceleration, self.position, self.velocity, applied, self.dt)
        except (ValueError, OverflowError, np.linalg.LinAlgError):  # math.sin(inf) in a stage of a diverging step
            q = qd = math.nan
        finite = (math.isfinite(q) and math.isfinite(qd)) if self.scalar else (
            bool(np.all(np.isfinite(q))) and bool(np.all(np.isfinite(qd))))
        self._advance_to(q, qd, finite)

    def _advance_to(self, q: float | np.ndarray, qd: float | np.ndarray, finite: bool) -> None:
        """The step's end state becomes the state (PlantDivergedError where it is not finite)."""
        if not finite:
            raise PlantDivergedError(f'plant state became non-finite at t = {self.time + self.dt:.6f} s')
        self.position, self.velocity = q, qd
        self.steps += 1

    def step_measured(self, torque: float | np.ndarray) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
        """step(torque), then measure(): for a plant with a compiled step (n joints) one compiled call
        (irb_model.arm_kernels.sim_step), which gives the same numbers as the two."""
        arguments = self._fused() if self._fused is not None and self._compiled is not None else None
        command = np.ascontiguousarray(torque, dtype=float)  # the kernel's one signature (no recompile)
        if arguments is None or command.shape != (self.n,) or not self._room_for_draws():
            self.step(torque)
            return self.measure()
        torque_noise, sensor_noise = self._torque_noise, self._sensor_noise
        q, qd, applied, saturated, finite, q_measured, qd_measured, torque_noise._used, sensor_noise._used = (
            _compiled_sim_step()(self.position, self.velocity, command, self.effort_limit, self.dt,
                                 self._imperfections()[0], torque_noise._block, torque_noise._used,
                                 sensor_noise._block, sensor_noise._used, *arguments))
        if saturated:
            self.saturated_steps += 1
        self.applied_effort = applied
        self._advance_to(q, qd, finite)
        return q_measured, qd_measured

    def _room_for_draws(self) -> bool:
        """Refill the noise blocks where step and measure would (a block's first draw refills it); False where
        measure's second draw would refill the sensor block (never, with two draws a step in blocks of 4096):
        the separate calls then."""
        _, torque_draws, sensor_draws = self._imperfections()
        torque_noise, sensor_noise = self._torque_noise, self._sensor_noise
        if torque_draws and torque_noise._used + torque_draws > len(torque_noise._block):
            torque_noise.refill(self.n)
        if sensor_draws and sensor_noise._used + self.n > len(sensor_noise._block):
            sensor_noise.refill(self.n)
        return sensor_noise._used + sensor_draws <= len(sensor_noise._block)

    def warm_up(self) -> None:
        """Load (or compile) the compiled step now, with no effect on the run: a node calls it before its first
        state, so that its first step does not wait for numba."""
        arguments = self._fused() if self._fused is not None else None
        if arguments is not None:
            n = self.n
            _compiled_sim_step()(self.position.copy(), self.velocity.copy(), np.zeros(n), self.effort_limit, self.dt,
                                 np.zeros(5), np.zeros(0), 0, np.zeros(0), 0, *arguments)

    def _imperfections(self) -> tuple[np.ndarray, int, int]:
        """MeasurementOptions in the compiled step's order, and the draws a step takes from the torque and the
        sensor noise (cached for these options)."""
        m = self.measurement
        if self._imperfections_of is not m:
            self._imperfections_cached = (
                np.array([m.torque_noise_std, m.position_noise_std, m.velocity_noise_std, m.position_resolution,
                          m.velocity_resolution]),
                self.n if m.torque_noise_std > 0.0 else 0,
                self.n * ((m.position_noise_std > 0.0) + (m.velocity_noise_std > 0.0)))
            self._imperfections_of = m
        return self._imperfections_cached

    def measure(self) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
        """Measured (q [rad], q' [rad/s]): true state + white noise, then quantized (per joint)."""
        m = self.measurement
        q, qd = self.position, self.velocity
        if m.position_noise_std > 0.0:
            q = q + self._noise(self._sensor_noise, m.position_noise_std)
        if m.velocity_noise_std > 0.0:
            qd = qd + self._noise(self._sensor_noise, m.velocity_noise_std)
        if self.scalar:
            return _quantize(q, m.position_resolution), _quantize(qd, m.velocity_resolution)
        return _quantize_array(q, m.position_resolution), _quantize_array(qd, m.velocity_resolution)


def _quantize_array(values: np.ndarray, resolution: float) -> np.ndarray:
    return np.round(values / resolution) * resolution if resolution > 0.0 else np.array(values, dtype=float)


@dataclass(frozen=True)
class Joint6SimConfig:
    """Everything that defines a simulated joint-6 run; the node and offline tools fill it from their options.

    stribeck_static_level: breakaway friction level [rad/s^2] (k1's units), None = Stribeck effect off.
    cable: cable-tube disturbance options, None = off. payload: a name from irb_model.payload.PAYLOADS.
    grasp: the friction limit of the gripper's hold (irb_model.grasp), None = the payload is rigidly attached.
    seed: None draws fresh entropy (a different cable tube and noise every run, like the robot).
    """

    params: Joint6Params
    dt: float = 1e-3
    effort_limit: float = 150.0
    payload: str = 'empty'
    grasp: GraspOptions | None = None
    stribeck_static_level: float | None = None
    stribeck_velocity: float = 0.05
    cable: CableTubeOptions | None = None
    measurement: MeasurementOptions = field(default_factory=MeasurementOptions)
    seed: int | None = None
    initial_position: float = 0.0
    initial_velocity: float = 0.0


def build_joint6_simulator(config: Joint6SimConfig) -> PlantSimulator:
    """The true plant of a run: payload applied to theta, then the enabled effects, then the sampler."""
    base = config.params.require_physical()
    payload = payload_by_name(config.payload)
    params = apply_payload(base, payload)
    seeds = np.random.SeedSequence(config.seed)
    plant_seed, sampler_seed = seeds.spawn(2)
    # Friction torques do not change with the load (irb_model.payload): the breakaway level scales like k1.
    stribeck = (StribeckFriction(config.stribeck_static_level * params.ku / base.ku, config.stribeck_velocity)
                if config.stribeck_static_level is not None else None)
    cable = (CableTubeDisturbance(config.cable, np.random.default_rng(plant_seed))
             if config.cable is not None else None)
    plant: Plant
    if config.grasp is not None and payload.parts:
        arm_stribeck = (StribeckFriction(config.stribeck_static_level, config.stribeck_velocity)
                        if config.stribeck_static_level is not None else None)
        plant = GraspedPayloadPlant(base, payload, config.grasp, stribeck=arm_stribeck, cable=cable)
    else:
        plant = Joint6Plant(params, stribeck=stribeck, cable=cable)
    return PlantSimulator(plant, config.dt, config.effort_limit, config.measurement,
                          seed=int(sampler_seed.generate_state(1)[0]),
                          initial_position=config.initial_position, initial_velocity=config.initial_velocity)
