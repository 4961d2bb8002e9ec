"""The USM model of thesis chapter 4 as plain functions over a parameter object (docs/plant.md).

``params`` (UsmParams, load_params), ``kinematics`` (poses, Jacobians, twists), ``dynamics`` (M, C zeta,
D zeta, g, B, the state derivative), with ``link_model``, ``spatial``, ``damping`` and ``so3`` beneath.
"""
