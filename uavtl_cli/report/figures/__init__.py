"""The figures of the paper's section V, drawn from run folders (matplotlib, Agg backend).

Every builder takes the classified runs and returns the PNG it wrote, or raises ``Skip`` with
the reason a figure cannot be drawn from the runs at hand (the report lists it as skipped).
``common`` holds what they share; ``teachers`` draws figures 1-4, ``transfer`` figure 5 and
``radio`` figure 6.
"""

from uavtl_cli.report.figures.common import SMOOTH_EPISODES, aggregate_curves, moving_average
from uavtl_cli.report.figures.radio import fig_radio_maps
from uavtl_cli.report.figures.teachers import (
    failure_bars,
    fig_dth_effect,
    fig_return_curves,
    fig_success_curves,
    fig_training_failures,
)
from uavtl_cli.report.figures.transfer import fig_transfer_curves

FIGURES = {
    "fig1_success_vs_episode": "greedy evaluation success vs training episode of the sub6 "
    "teachers, robust vs dueling, per environment (mean and 1-SD band over seeds, default d_th)",
    "fig2_training_failures": "radio failures per training episode of the finished sub6 "
    "teachers, robust vs dueling, per environment (mean over seeds of each run's mean; error "
    "bars: SD over seeds; dashed: the budget d_th)",
    "fig3_return_vs_episode": f"training return vs episode of the sub6 teachers "
    f"({SMOOTH_EPISODES}-episode moving average; mean and 1-SD band over seeds)",
    "fig4_dth_effect": "final success and mean path length vs the failure budget d_th of the "
    "sub6 teachers (final_eval.json; mean and SD over seeds)",
    "fig5_transfer_success": "greedy evaluation success vs episode at mmwave: transfer from a "
    "robust and from a dueling teacher against learning from scratch (mean and 1-SD band)",
    "fig6_radio_maps_highrise": "highrise radio maps (mean SINR, failure cells outlined) at sub6 "
    "and mmwave with paths returned from the first standard evaluation starts",
}


__all__ = [
    "FIGURES",
    "aggregate_curves",
    "failure_bars",
    "fig_dth_effect",
    "fig_radio_maps",
    "fig_return_curves",
    "fig_success_curves",
    "fig_training_failures",
    "fig_transfer_curves",
    "moving_average",
]
