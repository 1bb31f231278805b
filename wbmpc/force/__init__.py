"""The hand force on the object (paper Sec. VIII-A, Eq. 8): measured wrenches, the reactive,
friction and online models that predict it along the horizon, their fit and their files.
"""
