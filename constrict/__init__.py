"""constrict: Helfrich membrane neck constriction (axisymmetric and 3D FEniCSx models).

Subpackages beside this one: ``weakforms`` (UFL forms, no solving),
``geometry`` (gmsh charts), ``solvers`` (Newton/SNES, continuation, the
axisymmetric shape equations), ``studies`` (drivers and TOML configs).
"""
__version__ = "0.1.0"
