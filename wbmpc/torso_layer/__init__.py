"""The torso layer (paper Sec. VII): the cart-table model with the hand force, the LQ
preview law (the baseline) and the receding-horizon QP with the ZMP and the torso
workspace as hard constraints, and a cart-table closed loop to compare them on.
"""
