"""The thesis's chapter-4 experiments as cases: scenario, omega, controller, parameter set, limiter.

Scenarios (thesis Table 4.1 and §4.2): e, m, t, b = empty gripper, stick at its centre, stick long end up,
broom brush down; eNFC = e without friction compensation; el5k5 = e with lambda1 = K = 5. References are thesis
Table 4.2, pi/2 sin(omega t), plus omega = 0.8 for the broom (where the thesis lost it).

Parameter sets, theta_hat of the controller for a scenario whose true loaded theta is theta*:
- 'true': theta* (the arm's Table 3.2 with the payload by eq. 3.6-3.10);
- 'identified': the identified arm (empty gripper) with the known payload added by eq. 3.6-3.10;
- 'thesis': the identified arm for every scenario, payload ignored (what the thesis did);
- '+20%' / '-20%': every physical coefficient of eq. 4.3 (J, k1/ku .. k4/ku) 20 % too large / small, i.e.
  ku* / 1.2 (or / 0.8) with k1..k4 unchanged.

The baseline ('pd') is PD + gravity compensation with the feedback gains the PBRC law has around the
reference (eq. 4.3 linearised): kp = K lambda1 / ku_hat, kd = (K + lambda2) / ku_hat, gravity from the same
theta_hat, and no feedforward of q_d'' or friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from irb_control.pbrc import PbrcGains, physical_parameters
from irb_model.errors import InputError
from irb_model.params import Joint6Params
from irb_model.payload import apply_payload, payload_by_name

AMPLITUDE = math.pi / 2  # thesis Table 4.2
OMEGAS = (0.1, 0.5, 1.5, 2.3)  # thesis Table 4.2
BROOM_LOSS_OMEGA = 0.8  # thesis §4.2: the broom was lost at this omega after 44 s
TRANSIENT = 10.0  # s left out of the statistics (the PBRC error decays like exp(-lambda t), lambda >= 1/s)
SCENARIOS = {'e': 'empty', 'm': 'stick_centre', 't': 'stick_top', 'b': 'broom', 'eNFC': 'empty', 'el5k5': 'empty'}
PARAMETER_SETS = ('true', 'identified', 'thesis', '+20%', '-20%')


@dataclass(frozen=True)
class Case:
    scenario: str
    omega: float
    controller: str = 'pbrc'  # 'pbrc' | 'pd'
    parameters: str = 'identified'
    limited: bool = False  # reference_node's limiter on (grasp, velocity, acceleration, effort)
    robust: bool = False  # the robust term of eq. 2.80 with rho = robust_rho(theta_hat)
    duration: float = field(default=0.0)

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise InputError(f'unknown scenario {self.scenario!r}; choose one of {", ".join(SCENARIOS)}')
        if self.controller not in ('pbrc', 'pd'):
            raise InputError(f'controller must be pbrc or pd, got {self.controller!r}')
        if self.parameters not in PARAMETER_SETS:
            raise InputError(f'unknown parameter set {self.parameters!r}')
        if self.duration == 0.0:  # one full period after the transient, at least 20 s of statistics
            period = 2.0 * math.pi / self.omega
            object.__setattr__(self, 'duration', TRANSIENT + max(20.0, period))

    @property
    def key(self) -> tuple:
        """What identifies a case in a result set (`index_results`)."""
        return (self.scenario, self.omega, self.controller, self.parameters, self.limited, self.robust)

    @property
    def payload(self) -> str:
        return SCENARIOS[self.scenario]

    @property
    def name(self) -> str:
        suffix = ('-limited' if self.limited else '') + ('-robust' if self.robust else '')
        return f'{self.scenario}-w{self.omega:g}-{self.controller}-{self.parameters}{suffix}'.replace('%', 'pct')

    def gains(self) -> PbrcGains:
        """Thesis gains (lambda1 = 2, lambda2 = 1, K = 2); el5k5: lambda1 = K = 5; eNFC: no friction terms."""
        if self.scenario == 'el5k5':
            return PbrcGains(lambda1=5.0, lambda2=1.0, K=5.0)
        return PbrcGains(friction_compensation=self.scenario != 'eNFC')

    def theta_hat(self, true_arm: Joint6Params, identified_arm: Joint6Params) -> Joint6Params:
        """The controller's theta for this case (module docstring)."""
        payload = payload_by_name(self.payload)
        if self.parameters == 'identified':
            return apply_payload(identified_arm, payload)
        if self.parameters == 'thesis':
            return identified_arm
        loaded = apply_payload(true_arm, payload)
        scale = {'true': 1.0, '+20%': 1.2, '-20%': 0.8}[self.parameters]
        return loaded.replace(ku=loaded.ku / scale)

    def robust_rho(self, theta_hat: Joint6Params) -> float:
        """rho of eq. 2.79 for the +-20 % sets: |theta - theta_hat| = 0.2 |theta*| <= 0.25 |theta_hat| (theta_hat
        = 1.2 or 0.8 theta* in physical units), so rho = 0.25 |theta_hat|; 0 when not `robust`."""
        if not self.robust:
            return 0.0
        return 0.25 * math.sqrt(sum(x * x for x in physical_parameters(theta_hat)))

    def pd_gains(self, theta_hat: Joint6Params) -> tuple[float, float]:
        """(kp [N m/rad], kd [N m s/rad]) matching the PBRC feedback: K lambda1 / ku, (K + lambda2) / ku."""
        g = self.gains()
        return g.K * g.lambda1 / theta_hat.ku, (g.K + g.lambda2) / theta_hat.ku


def thesis_cases() -> list[Case]:
    """What the thesis ran (e/m/t/b x Table 4.2, eNFC and el5k5), identified parameters, each with the PD
    baseline; the broom at 0.8 rad/s unlimited (lost in the thesis) and, with the limiter, at every omega
    where unlimited it is lost."""
    cases = []
    for omega in OMEGAS:
        for scenario in ('e', 'm', 't', 'b'):
            cases += [Case(scenario, omega), Case(scenario, omega, controller='pd')]
        cases += [Case('eNFC', omega), Case('el5k5', omega)]
    cases += [Case('b', BROOM_LOSS_OMEGA, duration=90.0), Case('b', BROOM_LOSS_OMEGA, limited=True, duration=90.0),
              Case('b', 1.5, limited=True), Case('b', 2.3, limited=True)]
    return cases


def full_cases() -> list[Case]:
    """thesis_cases plus the true, thesis-style and +-20 % parameter sets (the latter without and with the
    robust term) for e/m/t/b x Table 4.2."""
    extra = [Case(scenario, omega, parameters=parameters)
             for parameters in ('true', 'thesis', '+20%', '-20%') for omega in OMEGAS for scenario in 'emtb']
    extra += [Case(scenario, omega, parameters=parameters, robust=True)
              for parameters in ('+20%', '-20%') for omega in OMEGAS for scenario in 'emtb']
    return thesis_cases() + extra


CASE_SETS = {'thesis': thesis_cases, 'full': full_cases}


@dataclass(frozen=True)
class CaseResult:
    case: Case
    effective_omega: float  # after the limiter [rad/s]
    max_error: float  # max |q~| after TRANSIENT [rad]
    rms_error: float  # RMS q~ after TRANSIENT [rad]
    lost_at: float | None  # payload lost at this simulated time [s]
    real_time_factor: float


def index_results(results: list[CaseResult]) -> dict[tuple, CaseResult]:
    """Results by `Case.key`."""
    return {r.case.key: r for r in results}


def tracking_statistics(t: np.ndarray, q: np.ndarray, omega: float) -> tuple[float, float]:
    """(max |q~|, RMS q~) after TRANSIENT for q_d = AMPLITUDE sin(omega t) (eq. 4.1, 4.7)."""
    settled = t > TRANSIENT
    if not np.any(settled):
        raise InputError(f'the run is shorter than the {TRANSIENT:g} s transient')
    error = q[settled] - AMPLITUDE * np.sin(omega * t[settled])
    return float(np.max(np.abs(error))), float(np.sqrt(np.mean(error * error)))
