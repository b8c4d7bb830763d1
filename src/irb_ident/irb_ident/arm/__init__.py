"""The whole-arm method (ROS-free): `processing` (record -> y = W_b theta_b), `estimators` (OLS, WLS, physically
consistent), `iv` (instrumental variables from a simulated twin; LoopSpec, the loop a bag was recorded under),
`identify` (identify_arm: regression, estimate, held-out metrics, warnings), `report` (headline, plots), `design`
(the whole-arm excitation design) and `trajectory_file` (its YAML file)."""

__all__ = ['design', 'estimators', 'identify', 'iv', 'processing', 'report', 'trajectory_file']
