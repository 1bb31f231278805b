"""The 150 ms replan (paper Sec. IV): object layer -> force -> torso -> joints, with the
strategies it is handed (free hands, force model) and the run observers' view.
"""
