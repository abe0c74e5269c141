"""Figures of worlds and rollouts, after the paper's Figs. 14-15 (matplotlib, no pyplot).

Figures are built as ``matplotlib.figure.Figure`` objects with an Agg canvas, never through pyplot, so
nothing is registered in pyplot's global figure list and no GUI backend is touched. Colours are the
Okabe-Ito palette (safe for colour-blind readers); the speed colour map is viridis.

One module per family of figures: ``rollout`` (one recorded rollout and its Lyapunov check), ``step``
(the planner's view at one step), ``field`` (velocity fields), ``suites`` (many worlds, several
planners), ``tuning`` (tuning curves) and ``tables`` (the paper's Tables 3-4); what they share (colours,
style, the world drawing, saving) in ``common``.
"""

from turnpoint_jax.plotting.common import (
    BLACK,
    BLUE,
    GREEN,
    METRIC_LABELS,
    OBSTACLE_GREY,
    ORANGE,
    PALETTE,
    PURPLE,
    SKY_BLUE,
    SPEED_CMAP,
    STYLE,
    VERMILLION,
    YELLOW,
    check_plot_path,
    padded_world,
    plot_world,
    save_figure,
    styled,
    supported_formats,
)
from turnpoint_jax.plotting.field import FIELD_TITLES, velocity_field, velocity_field_figure
from turnpoint_jax.plotting.rollout import lyapunov_figure, plot_rollout, rollout_figure
from turnpoint_jax.plotting.step import (
    CORNER_COLOUR,
    FREE_COLOUR,
    StepView,
    plot_step,
    record_step_view,
    step_view,
)
from turnpoint_jax.plotting.suites import OUTCOME_COLOURS, compare_figure, suite_figure, suite_grid_figure
from turnpoint_jax.plotting.tables import PAPER_TABLES, paper_tables_figure
from turnpoint_jax.plotting.tuning import VALIDATION_TIME_COLUMNS, learning_curve_figure

__all__ = [
    "BLACK",
    "BLUE",
    "CORNER_COLOUR",
    "FIELD_TITLES",
    "FREE_COLOUR",
    "GREEN",
    "METRIC_LABELS",
    "OBSTACLE_GREY",
    "ORANGE",
    "OUTCOME_COLOURS",
    "PALETTE",
    "PAPER_TABLES",
    "PURPLE",
    "SKY_BLUE",
    "SPEED_CMAP",
    "STYLE",
    "VALIDATION_TIME_COLUMNS",
    "VERMILLION",
    "YELLOW",
    "StepView",
    "check_plot_path",
    "compare_figure",
    "learning_curve_figure",
    "lyapunov_figure",
    "padded_world",
    "paper_tables_figure",
    "plot_rollout",
    "plot_step",
    "plot_world",
    "record_step_view",
    "rollout_figure",
    "save_figure",
    "step_view",
    "styled",
    "suite_figure",
    "suite_grid_figure",
    "supported_formats",
    "velocity_field",
    "velocity_field_figure",
]
