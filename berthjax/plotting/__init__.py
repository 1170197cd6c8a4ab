"""Figures (matplotlib, Agg backend): trajectories with hull outlines and time series.

One module a kind of figure — :mod:`.figure` (the shared helpers: hull outlines, map background,
phase colours and bands), :mod:`.scenarios`, :mod:`.mission` (with the actuator panels),
:mod:`.animation`, :mod:`.montecarlo`; every figure is importable from here."""

from __future__ import annotations

from .animation import animate_mission
from .figure import _plt, draw_map, hull_outline  # noqa: F401 (_plt: the Agg pyplot for experiments and identify_plot)
from .mission import plot_berthing, plot_mission, quay_distances
from .montecarlo import plot_montecarlo
from .scenarios import plot_dp, plot_encounter, plot_encounter_mc, plot_path_following, plot_plan, plot_turning_circle

__all__ = ["animate_mission", "draw_map", "hull_outline", "plot_berthing", "plot_dp", "plot_encounter", "plot_encounter_mc",
           "plot_mission", "plot_montecarlo", "plot_path_following", "plot_plan", "plot_turning_circle", "quay_distances"]
