"""Excitation, recording and identification of ABB IRB joint dynamics (thesis chapter 3); built in the identification issue."""
