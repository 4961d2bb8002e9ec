"""Reduced-attitude tracking with two torques (thesis chapter 3): error geometry, the law (3.9),
a rigid-body plant (3.1) and a cone-sweeping reference."""
