"""The whole-arm method: processing, estimators, instrumental variables, identification, excitation design."""
