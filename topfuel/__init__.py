"""topfuel: FMI co-simulation of a top fuel dragster.

Sub-packages
------------
topfuel.components    plain-Python physics (no FMI)
topfuel.fmus          pythonfmu wrappers and the FMU/SSP build
topfuel.orchestrator  fmpy-based fixed-step co-simulation master
topfuel.timeslip      race time-slip analysis (thesis chapter 2)
"""
__version__ = "0.1.0"
