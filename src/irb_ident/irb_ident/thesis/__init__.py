"""The thesis's method for one joint, eq. 3.11 (ROS-free): `identify` (the state-variable-filter regression of
eq. 3.12-3.19: theta1, theta2, bounded, verification), `rls` (online recursive least squares), `report` (the
summary table, the thesis's figures)."""

__all__ = ['identify', 'report', 'rls']
