"""Simulation: scenario files, the built-in simulator and the optimum it knows."""

from .scenario import Scenario, Switch
from .simulator import BatchSimulator, Simulator
from .truth import GroundTruth

__all__ = ["BatchSimulator", "GroundTruth", "Scenario", "Simulator", "Switch"]
