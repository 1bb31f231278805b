"""The whole-body layer (paper Sec. V): a differential QP IK on Pinocchio, the 2 s joint
horizon it solves and validates, and the multi-body ZMP it is checked with.
"""
