"""Excitation, recording and identification of ABB IRB joint dynamics (thesis chapter 3).

The identification issue fills this package; for now it holds no modules.
"""
