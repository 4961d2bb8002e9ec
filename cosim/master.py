"""The master, by job: ``cosim.schedule`` (rates, the compiled calls), ``cosim.algorithms`` (Jacobi
and Gauss-Seidel, and which input values each block sees), ``cosim.simulation`` (a run) and
``cosim.subsystem`` (a diagram as a block). This module keeps the old import path working."""

from cosim.algorithms import METHODS, GaussSeidel, Jacobi, Master, create_master
from cosim.simulation import Simulation
from cosim.subsystem import Subsystem

__all__ = ["METHODS", "Master", "Jacobi", "GaussSeidel", "create_master", "Simulation", "Subsystem"]
