"""Structural control properties of the robot files (paper Sect. IV, Table I), no rclpy.

:mod:`.structural_properties` computes, for any planar chain, its equilibria, the Kalman
rank of the linearization at each, the integrability of the passive joints' constraint,
the CP-hinged flat output and the laws designed for it; :mod:`.analyze_robot` is the
``analyze_robot`` executable that prints them.
"""
