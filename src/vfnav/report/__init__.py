"""The HTML report of a run folder: figures, metrics, checks and an interactive 3D view.

The page needs no network: the 3D view is a small self-contained canvas viewer (drag to
rotate, wheel to zoom, slider for time) with the curve and trajectories embedded as JSON.
"""

from .html import TIMESERIES_LAYOUT, write_report

__all__ = ["write_report", "TIMESERIES_LAYOUT"]
