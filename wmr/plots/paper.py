"""The paper's Figs 2-8: which preset each comes from and how it is drawn."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from matplotlib.figure import Figure

from wmr.plots.run import heading_error, position_errors, torques, velocities, velocity
from wmr.trace import Trace

# File stem -> (preset, description, figure builder). The builders take [(label, trace), ...].
PAPER_FIGURES: dict[str, tuple[str, str, Callable]] = {
    "fig2_velocities": (
        "paper-velocity",
        "Fig. 2: velocities v, omega vs references",
        lambda r: velocities(r, "Fig. 2"),
    ),
    "fig3_torques": (
        "paper-velocity",
        "Fig. 3: input torques tau_r, tau_l",
        lambda r: torques(r, "Fig. 3"),
    ),
    "fig4_velocity": (
        "paper-ramp",
        "Fig. 4: forward velocity v vs ramp v_d = t",
        lambda r: velocity(r, "v", "Fig. 4"),
    ),
    "fig5_angular_velocity": (
        "paper-ramp",
        "Fig. 5: angular velocity omega vs omega_d = 0.5 t",
        lambda r: velocity(r, "omega", "Fig. 5"),
    ),
    "fig6_position_errors": (
        "paper-circle",
        "Fig. 6: position tracking errors x_e, y_e",
        lambda r: position_errors(r, "Fig. 6"),
    ),
    "fig7_angle_error": (
        "paper-circle",
        "Fig. 7: angle tracking error theta_e",
        lambda r: heading_error(r, "Fig. 7"),
    ),
    "fig8_torques": (
        "paper-circle",
        "Fig. 8: input torques tau_r, tau_l",
        lambda r: torques(r, "Fig. 8"),
    ),
}


def paper_figures(runs: dict[str, Sequence[tuple[str, Trace]]]) -> dict[str, Figure]:
    """Paper Figs 2-8 from ``{preset: [(plant, trace), ...]}``; figures whose preset is
    missing are skipped."""
    return {
        stem: build(runs[preset])
        for stem, (preset, _, build) in PAPER_FIGURES.items()
        if runs.get(preset)
    }
