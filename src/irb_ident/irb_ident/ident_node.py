"""ident_node: identification as a ROS 2 service (offline, from a bag) and online (recursive least squares)."""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from irb_bags import latest_bag
from irb_common import topics
from irb_common.diagnostics import OK, WARN, diagnostics_publisher, publish_status
from irb_common.outputs import FILE, check_output
from irb_common.parameters import ParamSpec, check_writable_file, declare_parameters
from irb_common.qos import STREAM_QOS
from irb_common.remote_parameters import RemoteParameters
from irb_common.runner import StoppableNode, run_node
from irb_common.services import ResendingCall
from irb_ident.acceptance import AcceptancePolicy, Evidence, assess
from irb_ident.arm.estimators import ESTIMATORS, consistent
from irb_ident.arm.online import OnlineArmIdentifier, OnlineOptions
from irb_ident.arm.payload import MAX_COM_STD, MAX_MASS_REL_STD, PayloadEstimate
from irb_ident.arm.report import headline
from irb_ident.pipeline import (
    ArmSpec,
    Joint6Spec,
    Outcome,
    assess_outcome,
    identify_bag,
    identify_payload_bag,
    write_outcome,
)
from irb_ident.thesis.identify import DEFAULT_LAMBDA
from irb_ident.thesis.rls import OnlineJoint6Identifier
from irb_model import JOINT_NAMES
from irb_model.arm import ArmModel
from irb_model.errors import InputError
from irb_model.params import PARAMETER_NAMES, Joint6Params, load_joint6_params
from irb_model.robots import load_robot

SUMMARY = """\
Identification of the joint-6 model (thesis eq. 3.11), or with `model` arm of a whole arm, as services.
  ~/estimate (std_srvs/Trigger): offline identification of the bag `bag_path` (or the newest bag under
      `bags_root`, i.e. the recorder's latest run), as irb-identify does; the response message is a readable
      summary; the chosen estimate (`estimate`) is published on ~/estimate (Float64MultiArray, labels k1..ku).
  ~/start, ~/stop, ~/reset (std_srvs/Trigger): online recursive least squares with forgetting factor
      `forgetting_factor` on /joint_states; the estimate, its covariance trace and the sample count are
      published on ~/online_estimate (labels k1..ku, covariance_trace, samples) and in /diagnostics.
Every ~/estimate is judged by the acceptance policy (irb_ident.acceptance): persistent excitation (regressor
condition <= acceptance.max_condition), physical signs (k1 >= 0, k2 >= 0, ku > 0), split-half agreement
(acceptance.max_split_half) and plausibility against the model it would replace (acceptance.max_change): the
parameters `previous_model` holds, else the k1..ku that `apply_to` holds now (read through its get_parameters
service when ~/estimate is called; it waits up to 5 s for the answer). A refused estimate is neither published
nor applied, and ~/estimate answers success=false with the reasons, unless `force_apply`. When `apply_to` names
a node, each accepted estimate is pushed to its parameters k1..ku through /<apply_to>/set_parameters.
With `model` arm, ~/estimate identifies every joint of `robot` from the bag as irb-identify --model arm does
(estimator `estimator`, validated on the last `holdout` of the record), answers with the per-joint torque-RMSE
table, cond, lag, warnings and the acceptance verdict (persistent excitation, split-half agreement, and
plausibility against the model it would replace: `previous_model`, a robot name or URDF, else the model `apply_to`
holds now, its model_file, or with model_file '' its description (its robot parameter, else this node's robot);
every joint's predicted torque along the record may scale against that model's by at most
acceptance.max_scale), publishes the base parameters on ~/estimate (labelled with their names), writes the
identified URDF to `model_out` (only when accepted; whole or not at all), and pushes its path to the
string parameter model_file of `apply_to` (the whole-arm controller). A refused model is neither published,
written nor pushed, unless `force_apply`. With model arm, ~/start, ~/stop, ~/reset run the online
identification of the arm (irb_ident.arm.online): sliding-window base-parameter least squares over /joint_states
(positions and efforts of every joint of `robot`, the logged velocity where given) with the offline processing,
the cut-off and lag decided on the first `online.warmup` s, rows added every `online.chunk` s, the estimate over
the last `online.window` s (estimator wls, or ols when `estimator` is ols), published on ~/online_estimate
(labels: the base parameters' names, then each name + '.std', then rows and cond) with checks 1-3 of the
policy in /diagnostics; with `estimate_from` live, ~/estimate judges that window's estimate (against the model
apply_to holds, as for a bag), writes model_out and pushes it, instead of reading a bag.
  ~/estimate_payload (std_srvs/Trigger), in either model: the part the arm carries in the bag (`bag_path`, else the
      newest under `bags_root`: a motion with the part, e.g. the wrist's designed excitation), `robot` being the
      arm's model without it (a robot name or the identified URDF model_out wrote), as irb-identify --model
      payload does (irb_ident.arm.payload): mass, centre of mass and inertia at the flange with standard
      deviations. Accepted when the mass is known to acceptance.payload_mass_rel_std of it and the centre of mass
      to acceptance.payload_com_std on every axis; then published on ~/payload (labels mass, com_x, com_y, com_z,
      ixx, iyy, izz, ixy, ixz, iyz, mass_std, com_x_std, com_y_std, com_z_std) and pushed to `apply_to` as its
      load data payload.mass, payload.com, payload.inertia in one request (pbrc_node judges them: rated payload,
      reach). A refused estimate is neither published nor pushed, unless `force_apply`."""

SPECS = [
    ParamSpec('model', 'joint6', "what ~/estimate identifies: 'joint6' = eq. 3.11 of `joint`; 'arm' = every "
              'joint of `robot` (base parameters)', choices=('joint6', 'arm')),
    ParamSpec('robot', '', "model arm: robot name (irb-robot list) or URDF path; required with model arm"),
    ParamSpec('estimator', 'consistent', 'model arm: base-parameter estimator of the published estimate '
              '(model_out always holds the physically consistent model, fitted for it after ols or wls)',
              choices=ESTIMATORS, read_only=False),
    ParamSpec('holdout', 0.3, 'model arm: share of the record (its end) held out for validation; 0 = none', '',
              0.0, 0.9, read_only=False),
    ParamSpec('model_out', '', "model arm: URDF file the identified model is written to (accepted only); '' = "
              'none', read_only=False),
    ParamSpec('bag_path', '', "bag directory for ~/estimate; '' = newest bag under bags_root", read_only=False),
    ParamSpec('bags_root', 'bags', 'where recorder_node writes its runs'),
    ParamSpec('joint', 'joint_6', 'joint to identify', choices=JOINT_NAMES),
    ParamSpec('lambda', DEFAULT_LAMBDA, 'state-variable filter pole', 'rad/s', 0.1, 1000.0),
    ParamSpec('estimate', 'theta2', 'estimate published and applied after ~/estimate',
              choices=('theta2', 'theta1', 'bounded')),
    ParamSpec('forgetting_factor', 1.0, 'RLS forgetting factor (1 = growing window)', '', 0.9, 1.0),
    ParamSpec('estimate_from', 'bag', "model arm: what ~/estimate identifies from: 'bag' (bag_path or the newest "
              "under bags_root) or 'live' (the online window, after ~/start)", choices=('bag', 'live'),
              read_only=False),
    ParamSpec('online.window', OnlineOptions.window_s, 'model arm online: the estimate\'s sliding window', 's',
              1.0, 600.0),
    ParamSpec('online.chunk', OnlineOptions.chunk_s, 'model arm online: rows are added every this long', 's',
              0.05, 60.0),
    ParamSpec('online.warmup', OnlineOptions.warmup_s, 'model arm online: the cut-off and lag are decided on '
              'this much of the stream first', 's', 1.0, 600.0),
    ParamSpec('publish_period', 0.1, 'period of ~/online_estimate', 's', 0.01, 10.0),
    ParamSpec('apply_to', '', "node whose k1..ku parameters (model arm: model_file, the path of model_out) "
              "receive accepted estimates; '' = none", read_only=False),
    ParamSpec('force_apply', False, 'publish and push estimates even when the acceptance policy refuses them',
              read_only=False),
    ParamSpec('previous_model', '', "the model an estimate must be plausible against: YAML k1..ku (model arm: a "
              "robot name or URDF); '' = what apply_to holds (nothing to compare with when apply_to is empty too)",
              read_only=False),
    ParamSpec('acceptance.max_condition', AcceptancePolicy().max_condition, 'largest accepted regressor '
              'condition (persistent excitation)', '', 1.0, 1e6, read_only=False),
    ParamSpec('acceptance.max_split_half', AcceptancePolicy().max_split_half, 'largest accepted prediction '
              'difference of the two halves\' estimates, share of ||y||', '', 1e-6, 10.0, read_only=False),
    ParamSpec('acceptance.max_change', AcceptancePolicy().max_change, 'joint6: largest accepted change of a '
              'parameter against the previous model, share of its value (or of its 1 % significance value)', '',
              1e-6, 10.0, read_only=False),
    ParamSpec('acceptance.max_scale', AcceptancePolicy().max_scale, 'model arm: largest accepted factor by which '
              "a joint's predicted torque along the record scales against the previous model's (both ways)", '',
              1.0, 1e3, read_only=False),
    ParamSpec('acceptance.payload_mass_rel_std', MAX_MASS_REL_STD, '~/estimate_payload: largest accepted standard '
              "deviation of the part's mass, share of the mass", '', 1e-6, 1.0, read_only=False),
    ParamSpec('acceptance.payload_com_std', MAX_COM_STD, "~/estimate_payload: largest accepted standard deviation "
              "of the part's centre of mass on any axis", 'm', 1e-6, 1.0, read_only=False),
]
TARGET_TIMEOUT = 5.0  # s: how long ~/estimate waits for apply_to's get_parameters (discovery can take seconds)
PUSH_TIMEOUT = 10.0  # s: how long a push to apply_to waits for its answer (resent every 2 s meanwhile)


def labelled(values: list[float], labels: list[str]) -> Float64MultiArray:
    msg = Float64MultiArray(data=[float(v) for v in values])
    msg.layout.dim = [MultiArrayDimension(label=','.join(labels), size=len(values), stride=len(values))]
    return msg


def _payload_values(found: PayloadEstimate) -> tuple[list[float], list[str]]:
    """~/payload's values and labels."""
    values = [found.mass, *found.com, *found.inertia, found.mass_std, *found.com_std]
    labels = ['mass', 'com_x', 'com_y', 'com_z', 'ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz', 'mass_std', 'com_x_std',
              'com_y_std', 'com_z_std']
    return values, labels


def _load_parameters(found: PayloadEstimate) -> list[Parameter]:
    """pbrc_node's load data payload.mass, payload.com, payload.inertia as one set_parameters request."""
    double, array = ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY
    return [Parameter(name='payload.mass', value=ParameterValue(type=double, double_value=found.mass)),
            Parameter(name='payload.com', value=ParameterValue(type=array, double_array_value=list(found.com))),
            Parameter(name='payload.inertia', value=ParameterValue(type=array,
                                                                   double_array_value=list(found.inertia)))]


class IdentNode(StoppableNode):
    def __init__(self) -> None:
        super().__init__('ident_node')
        self.p = declare_parameters(self, SPECS, on_change=self.p_update)
        self.arm = self._load_arm() if self.p['model'] == 'arm' else None
        self.estimate_pub = self.create_publisher(Float64MultiArray, '~/estimate', 10)
        self.online_pub = self.create_publisher(Float64MultiArray, '~/online_estimate', 10)
        self.payload_pub = self.create_publisher(Float64MultiArray, '~/payload', 10)
        self.diag_pub = diagnostics_publisher(self)
        self.create_service(Trigger, '~/estimate', self._on_estimate)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/estimate_payload', self._on_estimate_payload)
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_state, STREAM_QOS)
        self.create_timer(self.p['publish_period'], self._publish_online)
        self.online: OnlineJoint6Identifier | None = None
        self.running = False
        self.previous: tuple[int, float, float] | None = None  # (stamp ns, q, q') awaiting its torque
        self.dropped = 0
        self.last_offline = ''
        self.remote = RemoteParameters('ident_node_parameter_reader', self.context)
        # model arm online: the callback only queues samples; a worker thread processes chunks (a chunk's
        # regression takes tens of ms, which would hold the executor and drop /joint_states)
        self.online_arm: OnlineArmIdentifier | None = None
        self.online_arm_result = None  # the window's latest ArmIdentification
        self.arm_queue: deque[tuple[float, list[float], list[float], list[float] | None]] = deque()
        self.arm_lock = threading.Lock()
        self.arm_wake = threading.Event()
        self.arm_error = ''
        self.arm_worker: threading.Thread | None = None
        if self.arm is not None:
            self.arm_worker = threading.Thread(target=self._arm_loop, name='online_arm', daemon=True)
            self.arm_worker.start()
        if self.arm is None:
            self.get_logger().info('ready: ~/estimate (offline), ~/start ~/stop ~/reset (online RLS)')
        else:
            self.get_logger().info(f'ready: ~/estimate identifies {self.arm.name} ({self.arm.n} joints) from a bag')

    def _load_arm(self) -> ArmModel:
        robot = self.p['robot']
        if not robot:
            raise InputError("model arm needs robot (a robot name of irb-robot list or a URDF path)")
        try:
            arm = load_robot(robot)
        except (ValueError, OSError) as error:
            raise InputError(f'robot {robot}: {error}') from None
        check_writable_file(self.p['model_out'], 'model_out')
        return arm

    def p_update(self, changes: dict[str, Any]) -> None:
        if changes.get('model_out'):
            check_writable_file(changes['model_out'], 'model_out')  # InputError: the change is refused
        self.p.update(changes)

    # -- offline ------------------------------------------------------------------------------------------------
    def _bag(self) -> Path:
        if self.p['bag_path']:
            return Path(self.p['bag_path'])
        return latest_bag(Path(self.p['bags_root']))

    def _policy(self) -> AcceptancePolicy:
        return AcceptancePolicy(self.p['acceptance.max_condition'], self.p['acceptance.max_split_half'],
                                self.p['acceptance.max_change'], self.p['acceptance.max_scale'])

    def _previous(self) -> tuple[Joint6Params | None, str]:
        """The model an estimate replaces and where it comes from; InputError when it should be known but is not."""
        if self.p['previous_model']:
            return load_joint6_params(self.p['previous_model']), self.p['previous_model']
        target = self.p['apply_to'].strip('/')
        if not target:
            return None, 'none (apply_to and previous_model are empty)'
        values = self.remote.read(target, list(PARAMETER_NAMES), TARGET_TIMEOUT)
        if values is None:
            raise InputError(f'/{target}/get_parameters did not answer within {TARGET_TIMEOUT:g} s, so the estimate '
                             'cannot be checked against the parameters it holds')
        try:
            model = Joint6Params(*(v.double_value for v in values))
        except (TypeError, ValueError):
            raise InputError(f'/{target} does not hold the parameters k1..ku') from None
        self.get_logger().info(f'/{target} holds k1..ku = {", ".join(f"{v:.6g}" for v in model.as_tuple())}')
        return model, f'/{target} now'

    def _previous_arm(self) -> tuple[ArmModel | None, str]:
        """Model arm: the model an identified one replaces and where it comes from (previous_model, else what
        apply_to holds now); InputError when it should be known but cannot be read."""
        if self.p['previous_model']:
            return self._read_arm(self.p['previous_model'], 'previous_model'), self.p['previous_model']
        target = self.p['apply_to'].strip('/')
        if not target:
            return None, 'none (apply_to and previous_model are empty)'
        model_file, robot = (self._remote_string(target, name) for name in ('model_file', 'robot'))
        if model_file:
            return self._read_arm(model_file, f'/{target} model_file'), f'/{target} model_file {model_file}'
        if robot:
            return self._read_arm(robot, f'/{target} robot'), f'/{target}: the description of {robot}'
        return self.arm, f'/{target}: model_file empty, the description of {self.p["robot"]}'

    def _remote_string(self, target: str, name: str) -> str:
        """The string parameter `name` of node `target` ('' when it has none: get_parameters answers an undeclared
        name with no values); InputError when it does not answer."""
        values = self.remote.read(target, [name], TARGET_TIMEOUT)
        if values is None:
            raise InputError(f'/{target}/get_parameters did not answer within {TARGET_TIMEOUT:g} s, so the model '
                             'cannot be checked against the model it holds')
        return values[0].string_value if values and values[0].type == ParameterType.PARAMETER_STRING else ''

    @staticmethod
    def _read_arm(source: str, what: str) -> ArmModel:
        try:
            return load_robot(source)
        except (ValueError, OSError) as error:
            raise InputError(f'{what} {source} cannot be read as a model: {error}') from None

    def _on_estimate(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """~/estimate: irb_ident.pipeline.identify_bag on the bag (the command's pipeline), judged against the
        model it would replace (read after the identification)."""
        if self.arm is not None:
            return self._estimate_arm(response)
        started = time.monotonic()
        try:
            bag = self._bag()
            model = Joint6Spec(self.p['joint'], self.p['lambda'], estimate=self.p['estimate'])
            outcome = identify_bag(bag, model, judge=False)
            previous, source = self._previous()
            outcome = assess_outcome(outcome, previous, self._policy())
        except Exception as error:  # noqa: BLE001 - a service must answer, never take the node down
            return self._failed(response, error)
        result, estimate, verdict = outcome.result, outcome.estimate, outcome.verdict
        values = ', '.join(f'{n} = {getattr(estimate, n):.6g}' for n in PARAMETER_NAMES)
        exciting = 'persistently exciting' if result.persistently_exciting else 'NOT persistently exciting'
        lines = [f'{bag}: {result.n_samples} samples, cond {result.condition:.3g} ({exciting}), '
                 f'sigma^2 {result.sigma2:.3g}, fit {result.fit_percent:.1f} %', f'{outcome.label}: {values}',
                 f'acceptance (previous model: {source}): {verdict.summary()}']
        lines += [f'warning: {w}' for w in [*outcome.warnings, *result.warnings]]
        usable = verdict.accepted or self.p['force_apply']
        if usable:
            self.estimate_pub.publish(labelled(*outcome.published))
            lines.append(self._apply(estimate) + ('' if verdict.accepted else ' (FORCED: force_apply is true)'))
        else:
            lines.append('not published, not applied (force_apply overrides)')
        self.last_offline = lines[1]
        return self._answer(response, usable, lines, f'estimated in {time.monotonic() - started:.2f} s: '
                            f'{lines[1]}; {lines[2]}')

    def _estimate_arm(self, response: Trigger.Response) -> Trigger.Response:
        """~/estimate with model arm: irb_ident.pipeline.identify_bag on the bag, judged against the model it would
        replace (read first); model_out written only when accepted (or forced)."""
        started = time.monotonic()
        out = Path(self.p['model_out']).expanduser() if self.p['model_out'] else None
        force = self.p['force_apply']
        try:
            live = self.p['estimate_from'] == 'live'
            bag = Path('/joint_states (the online window)') if live else self._bag()
            previous, source = self._previous_arm()
            if out is not None:
                check_output(out, FILE)  # before the bag is read
            if live:
                outcome = self._live_outcome(for_file=out is not None)
            else:
                model = ArmSpec(self.arm, self.p['estimator'], self.p['holdout'] or None)
                outcome = identify_bag(bag, model, for_file=out is not None, judge=False,
                                       progress=lambda message: self.get_logger().debug(message))
            outcome = assess_outcome(outcome, previous, self._policy())
            written = out is not None and write_outcome(outcome, out, force)
        except Exception as error:  # noqa: BLE001 - a service must answer, never take the node down
            return self._failed(response, error)
        result, verdict = outcome.result, outcome.verdict
        lines = [f'{bag}: {headline(result)}', result.metrics_table()]
        lines += [f'warning: {w}' for w in result.warnings]
        lines.append(f'acceptance: {verdict.summary()}; previous model: {source}')
        usable = verdict.accepted or force
        forced = '' if verdict.accepted else ' (FORCED: force_apply is true)'
        if usable:
            self.estimate_pub.publish(labelled(*outcome.published))
            if written:
                lines.append(f'wrote the identified model to {out}{forced}')
                lines.append(self._push([Parameter(name='model_file', value=ParameterValue(
                    type=ParameterType.PARAMETER_STRING, string_value=str(out.resolve())))],
                    f'the model file {out.resolve()}'))
            else:
                lines.append(f'published{forced}; no model file written, none applied (model_out is empty)')
        else:
            lines.append('not published, not written, not applied (force_apply overrides)')
        return self._answer(response, usable, lines, f'estimated in {time.monotonic() - started:.2f} s: '
                            f'{lines[0]}; acceptance: {verdict.summary()}')

    def _on_estimate_payload(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """~/estimate_payload: irb_ident.pipeline.identify_payload_bag on the bag, `robot` the arm without the part;
        published and pushed to apply_to's load data when precise enough (or forced)."""
        started = time.monotonic()
        try:
            if not self.p['robot']:
                raise InputError("~/estimate_payload needs robot: the arm's model without the part (a robot name, "
                                 'or the identified URDF model_out wrote)')
            arm = self.arm if self.arm is not None else self._read_arm(self.p['robot'], 'robot')
            bag = self._bag()
            found = identify_payload_bag(bag, arm)
        except Exception as error:  # noqa: BLE001 - a service must answer, never take the node down
            return self._failed(response, error)
        problems = found.problems(self.p['acceptance.payload_mass_rel_std'], self.p['acceptance.payload_com_std'])
        verdict = 'accepted' if not problems else 'refused: ' + '; '.join(problems)
        lines = [f'{bag}: {found.summary()}', f'acceptance: {verdict}']
        usable = not problems or self.p['force_apply']
        if usable:
            self.payload_pub.publish(labelled(*_payload_values(found)))
            forced = '' if not problems else ' (FORCED: force_apply is true)'
            lines.append(self._push(_load_parameters(found), f'the load data ({found.mass:.4g} kg)') + forced)
        else:
            lines.append('not published, not applied (force_apply overrides)')
        return self._answer(response, usable, lines, f'estimated in {time.monotonic() - started:.2f} s: '
                            f'{lines[0]}; acceptance: {verdict}')

    def _live_outcome(self, for_file: bool) -> Outcome:
        """The online window's identification as an outcome to judge (InputError before ~/start or rows)."""
        with self.arm_lock:
            if self.online_arm is None:
                raise InputError('estimate_from live: no online window yet (call ~/start and stream /joint_states)')
            result = self.online_arm.identification()
        fitted = consistent(result.train) if for_file else None
        return Outcome(Path('/joint_states'), ArmSpec(self.arm, result.estimate.estimator), result,
                       (fitted or result.estimate).estimator, fitted=fitted)

    def _failed(self, response: Trigger.Response, error: Exception) -> Trigger.Response:
        response.success, response.message = False, f'identification failed: {error}'
        self.get_logger().error(response.message)
        return response

    def _answer(self, response: Trigger.Response, usable: bool, lines: list[str], summary: str) -> Trigger.Response:
        response.success, response.message = usable, '\n'.join(lines)
        if usable:  # two call sites: rclpy refuses one call site logging at two severities
            self.get_logger().info(summary)
        else:
            self.get_logger().error(summary)
        return response

    def _apply(self, estimate: Joint6Params) -> str:
        """Push k1..ku to `apply_to` through its set_parameters service (asynchronously)."""
        return self._push([Parameter(name=n, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                  double_value=getattr(estimate, n)))
                           for n in PARAMETER_NAMES], 'the estimate')

    def _push(self, parameters: list[Parameter], what: str) -> str:
        """Set `parameters` on `apply_to` through its set_parameters service (asynchronously; its answer is
        logged)."""
        target = self.p['apply_to'].strip('/')
        if not target:
            return 'not applied (apply_to is empty)'
        client = self.create_client(SetParameters, f'/{target}/set_parameters')
        if not client.service_is_ready() and not client.wait_for_service(timeout_sec=2.0):
            self.destroy_client(client)
            return f'not applied: /{target}/set_parameters is not available'
        request = SetParameters.Request(parameters=parameters)

        def done(response: SetParameters.Response | None) -> None:
            if response is None:
                self.get_logger().error(f'{target} did not answer within {PUSH_TIMEOUT:g} s: {what} may not be '
                                        'applied')
            elif refused := [r.reason for r in response.results if not r.successful]:
                self.get_logger().error(f'{target} refused {what}: {"; ".join(refused)}')
            else:
                self.get_logger().info(f'applied {what} to {target}')
            self.destroy_client(client)

        # Setting the same values twice does what once does: resent while unanswered (a response lost to
        # discovery; irb_common.services), driven by a timer of this node's executor.
        ResendingCall(self, client, request, done, timeout=PUSH_TIMEOUT)
        return f'applying to {target} (see the log for its answer)'

    # -- online -------------------------------------------------------------------------------------------------
    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.running = True
        response.success, response.message = True, 'online identification running'
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.running = False
        if self.arm is not None:
            with self.arm_lock:
                samples = self.online_arm.samples if self.online_arm else 0
        else:
            samples = self.online.samples if self.online else 0
        response.success, response.message = True, f'online identification stopped after {samples} samples'
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.online, self.previous, self.dropped = None, None, 0
        with self.arm_lock:
            self.online_arm, self.online_arm_result, self.arm_error = None, None, ''
            self.arm_queue.clear()
        response.success, response.message = True, 'online estimate reset'
        return response

    def _on_state(self, msg: JointState) -> None:
        if not self.running:
            return
        if self.arm is not None:
            self._queue_arm_state(msg)
            return
        joint = self.p['joint']
        if joint not in msg.name:
            return
        i = msg.name.index(joint)
        if i >= min(len(msg.position), len(msg.velocity), len(msg.effort)):
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        q, qd, effort = msg.position[i], msg.velocity[i], msg.effort[i]
        if not all(math.isfinite(x) for x in (q, qd, effort)):
            return
        previous = self.previous
        self.previous = (stamp, q, qd)
        if previous is None or stamp <= previous[0]:
            return  # first sample, or a repeated start-up state
        dt = (stamp - previous[0]) * 1e-9
        if self.online is None:
            self.online = OnlineJoint6Identifier(dt, lam=self.p['lambda'], forgetting=self.p['forgetting_factor'])
        elif abs(dt - self.online.dt) > 0.01 * self.online.dt:
            self.dropped += 1  # a gap: the filters assume even sampling; restart them (theta and P are kept)
            self.get_logger().warn(f'gap of {dt * 1e3:.2f} ms in /joint_states', throttle_duration_sec=1.0)
            self.online.restart_filters()
            return
        # The effort stamped at this sample is the torque that acted after the previous one.
        try:
            self.online.update(previous[1], previous[2], effort)
        except ValueError as error:
            self.get_logger().error(f'{error}; online estimate reset')
            self.online.reset()

    def _queue_arm_state(self, msg: JointState) -> None:
        """Model arm: the state's positions, efforts (and velocities where given) in the arm's joint order, queued
        for the worker; a state without every joint's position and effort is skipped."""
        try:
            index = [msg.name.index(name) for name in self.arm.joint_names]
        except ValueError:
            return
        if max(index) >= min(len(msg.position), len(msg.effort)):
            return
        velocity = [msg.velocity[i] for i in index] if max(index) < len(msg.velocity) else None
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.arm_queue.append((stamp, [msg.position[i] for i in index], [msg.effort[i] for i in index], velocity))
        self.arm_wake.set()

    def _arm_loop(self) -> None:
        """The worker: queued states into the online identifier (created at the second state: its rate from the
        stamps), the window's identification after each chunk."""
        first: float | None = None
        while True:
            self.arm_wake.wait(0.5)
            self.arm_wake.clear()
            if not self.arm_queue:
                continue
            taken = False
            with self.arm_lock:
                while self.arm_queue:
                    stamp, q, tau, qd = self.arm_queue.popleft()
                    if self.online_arm is None:
                        if first is None or stamp <= first:
                            first = stamp
                            continue
                        options = OnlineOptions(self.p['online.window'], self.p['online.chunk'],
                                                self.p['online.warmup'],
                                                'ols' if self.p['estimator'] == 'ols' else 'wls')
                        self.online_arm = OnlineArmIdentifier(self.arm, 1.0 / (stamp - first), options)
                    try:
                        taken |= self.online_arm.add(np.array(q), np.array(tau), None if qd is None else np.array(qd),
                                                     stamp)
                    except (InputError, ValueError, np.linalg.LinAlgError) as error:
                        self.arm_error = str(error)
                if taken:
                    try:
                        self.online_arm_result = self.online_arm.identification()
                    except (InputError, np.linalg.LinAlgError) as error:
                        self.arm_error = str(error)

    def _publish_online(self) -> None:
        if self.arm is not None:
            self._publish_online_arm()
            return
        if self.online is None:
            return
        estimate = self.online.estimate
        self.online_pub.publish(labelled([*estimate.as_tuple(), self.online.covariance_trace, self.online.samples],
                                         [*PARAMETER_NAMES, 'covariance_trace', 'samples']))
        problems = estimate.physical_problems()
        values = {**{n: f'{getattr(estimate, n):.6g}' for n in PARAMETER_NAMES},
                  'covariance_trace': f'{self.online.covariance_trace:.3g}', 'samples': self.online.samples,
                  'gaps': self.dropped}
        publish_status(self, self.diag_pub, 'ident_node: online RLS', 'irb140_joint6', WARN if problems else OK,
                       '; '.join(problems) or ('running' if self.running else 'stopped'), values)

    def _publish_online_arm(self) -> None:
        """~/online_estimate and /diagnostics of the arm's window: the estimate, its standard deviations, rows,
        cond, and checks 1-3 of the acceptance policy."""
        if not self.arm_lock.acquire(blocking=False):
            return  # the worker is taking a chunk: the next period publishes (the executor never waits on it)
        try:
            result, online, error = self.online_arm_result, self.online_arm, self.arm_error
            samples, gaps = (online.samples, online.gaps) if online is not None else (0, 0)
        finally:
            self.arm_lock.release()
        if result is None:
            if online is not None or error:
                publish_status(self, self.diag_pub, 'ident_node: online arm', self.arm.name, WARN,
                               error or 'warming up', {'samples': samples})
            return
        names = list(result.base.names)
        estimate = result.estimate
        self.online_pub.publish(labelled([*estimate.theta, *estimate.std, len(result.train.y), result.condition],
                                         [*names, *(f'{n}.std' for n in names), 'rows', 'cond']))
        verdict = assess(Evidence(result.base.names, estimate.theta, result.train.w, result.train.y), None,
                         self._policy())
        publish_status(self, self.diag_pub, 'ident_node: online arm', self.arm.name,
                       OK if verdict.accepted else WARN, f'{"running" if self.running else "stopped"}; '
                       f'{verdict.summary()}', {'samples': samples, 'rows': len(result.train.y),
                                                'cond': f'{result.condition:.3g}', 'gaps': gaps,
                                                'window_s': self.p['online.window']})

    def close(self) -> None:
        self._publish_online()
        self.remote.close()


def main(argv: list[str] | None = None) -> int:
    return run_node(IdentNode, 'irb_ident', 'ident_node', SUMMARY, SPECS, argv)


if __name__ == '__main__':
    sys.exit(main())
