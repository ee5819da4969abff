"""Presenting runs: the HTML report, its figures and plots, report.png, the mesh gallery."""
