"""QP solver backends: the structured torso QP's and the whole-body IK's."""
