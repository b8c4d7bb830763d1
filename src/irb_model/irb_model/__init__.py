"""ROS-free dynamics of ABB IRB robots (joint 6 of the IRB 140 first; thesis chapters 2-3)."""

from irb_model.grasp import GraspedPayloadPlant, GraspOptions, axial_load
from irb_model.integrator import Plant, integrate, rk4_step
from irb_model.joint6 import CableTubeDisturbance, CableTubeOptions, Joint6Plant, StribeckFriction
from irb_model.params import PARAMETER_NAMES, Joint6Params, load_joint6_params, save_joint6_params
from irb_model.payload import PAYLOADS, Payload, PayloadPart, apply_payload, payload_by_name
from irb_model.simulator import (
    Joint6SimConfig,
    MeasurementOptions,
    PlantDivergedError,
    PlantSimulator,
    build_joint6_simulator,
)

JOINT_NAMES: tuple[str, ...] = tuple(f'joint_{i}' for i in range(1, 7))

__all__ = [
    'JOINT_NAMES', 'PARAMETER_NAMES', 'PAYLOADS', 'CableTubeDisturbance', 'CableTubeOptions', 'GraspOptions',
    'GraspedPayloadPlant', 'Joint6Params',
    'Joint6Plant', 'Joint6SimConfig', 'MeasurementOptions', 'Payload', 'PayloadPart', 'Plant',
    'PlantDivergedError', 'PlantSimulator', 'StribeckFriction', 'apply_payload', 'build_joint6_simulator',
    'axial_load', 'integrate', 'load_joint6_params', 'payload_by_name', 'rk4_step', 'save_joint6_params',
]
