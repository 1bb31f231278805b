"""The simulated robot (paper Sec. VIII-B): the MuJoCo scene built from the URDF with the
table on casters, its sensors, the balance stabilizer, the grippers and the executor
that runs the 2 ms feedback ticks.
"""
