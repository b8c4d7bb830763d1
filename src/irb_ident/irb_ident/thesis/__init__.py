"""The thesis's method for one joint: the state-variable-filter regression of eq. 3.12-3.19, online RLS, the report."""
