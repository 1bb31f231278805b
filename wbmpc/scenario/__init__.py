"""Scenario files (problems/scenarios), the shipped ones by name, and the planning-only
reports of `wbmpc plan`.
"""
