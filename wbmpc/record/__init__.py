"""What a run leaves behind: the trace and its events, reports and plots, videos, the
progress bar and console lines.
"""
