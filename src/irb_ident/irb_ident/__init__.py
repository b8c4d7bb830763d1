"""Excitation and identification of ABB IRB robots (thesis chapter 3), by method.

ROS-free: `excitation` (references: the thesis's sine, multisines, Fourier series), `simulated_run` (closed-loop
excitation runs without a ROS graph), `signals` (what both methods share: the zero-phase low-pass, spectra, the
cut-off rule, the residual's autocorrelation), `acceptance` (the estimate-acceptance policy), `pipeline` (bag ->
estimate -> verdict -> file, for either method); `thesis` (joint 6, eq. 3.11: the state-variable-filter regression,
online RLS, the report) and `arm` (the whole arm: processing, estimators, instrumental variables, identification,
report, excitation design, trajectory file). Nodes: `excitation_node`, `ident_node`; commands (`cli`): irb-excite,
irb-identify. Recording and bags are irb_bags'.
"""

__all__ = ['acceptance', 'arm', 'excitation', 'pipeline', 'signals', 'simulated_run', 'thesis']
