"""Faults injected from scenario files and the run guard that detects and rides them out."""
