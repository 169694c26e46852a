"""The scenario schema: every key a scenario YAML may set, its type, range and default.

One declarative tree serves three jobs: validation (unknown key, wrong type, out-of-range value),
the resolved defaults (docs/model.md, sections 1-5), and the schema table in docs/scenario-schema.md
(``python -m uavtl_cli.config.schema`` prints it, and a test keeps the doc in step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

# The largest failure budget and evaluation size a scenario or a command may ask for (the
# command-line options share them: a budget of 10**12 asked for terabytes).
MAX_FAILURE_BUDGET = 100_000
MAX_EVAL_EPISODES = 1_000_000


@dataclass(frozen=True)
class Field:
    """One leaf key. ``kind`` is the Python type after YAML parsing; floats accept ints."""

    kind: str  # "int", "float", "bool", "str", "floats", "points"
    default: Any
    doc: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] | None = None
    nullable: bool = False


Schema = dict[str, "Field | Schema"]


def _fading(model: str, k_db: float = 15.0, m: float = 3.0) -> Schema:
    return {
        "model": Field(
            "str",
            model,
            "small-scale fading power model",
            choices=("rayleigh", "rician", "nakagami"),
        ),
        "k_db": Field("float", k_db, "Rician K factor [dB] (model rician)"),
        "m": Field("float", m, "Nakagami-m shape, unit mean (model nakagami)", minimum=0.5),
    }


def _band(
    *,
    frequency_ghz: float,
    bandwidth_mhz: float,
    tx_power_dbm: float,
    noise_dbm: float | None,
    path_loss: str,
    fading_los: Schema,
    fading_nlos: Schema,
    array: str,
    n_vertical: int,
    n_horizontal: int,
    tilt_deg: float,
) -> Schema:
    return {
        "frequency_ghz": Field(
            "float", frequency_ghz, "carrier [GHz]", 0.0, exclusive_minimum=True
        ),
        "bandwidth_mhz": Field(
            "float", bandwidth_mhz, "bandwidth [MHz]", 0.0, exclusive_minimum=True
        ),
        "tx_power_dbm": Field("float", tx_power_dbm, "transmit power per sector [dBm]", -50, 80),
        "noise_dbm": Field(
            "float",
            noise_dbm,
            "noise power [dBm]; null means -174 dBm/Hz + 10 log10(B) + noise_figure_db",
            nullable=True,
        ),
        "noise_figure_db": Field(
            "float", 0.0, "receiver noise figure [dB] (when noise_dbm is null)", 0
        ),
        "path_loss": {
            "model": Field(
                "str",
                path_loss,
                "uma_av (3GPP TR 36.777) or power_law (X d^-alpha)",
                choices=("uma_av", "power_law"),
            ),
            "x_los": Field(
                "float", 5e-4, "power_law LoS intercept X_L (linear)", 0.0, exclusive_minimum=True
            ),
            "x_nlos": Field(
                "float", 5e-4, "power_law NLoS intercept X_NL (linear)", 0.0, exclusive_minimum=True
            ),
            "alpha_los": Field(
                "float", 2.0, "power_law LoS exponent", 0.0, 10.0, exclusive_minimum=True
            ),
            "alpha_nlos": Field(
                "float", 4.0, "power_law NLoS exponent", 0.0, 10.0, exclusive_minimum=True
            ),
            "shadowing": Field("bool", False, "log-normal shadowing, one draw per (cell, site)"),
            "shadow_sigma_los_db": Field(
                "float",
                None,
                "LoS shadowing sigma [dB]; null means 4.64 exp(-0.0066 h_UT)",
                0.0,
                nullable=True,
            ),
            "shadow_sigma_nlos_db": Field("float", 6.0, "NLoS shadowing sigma [dB]", 0.0),
        },
        "fading": {"los": fading_los, "nlos": fading_nlos},
        "array": {
            "type": Field("str", array, "ula (vertical) or upa", choices=("ula", "upa")),
            "n_vertical": Field("int", n_vertical, "elements per column", 1, 256),
            "n_horizontal": Field("int", n_horizontal, "columns (1 for a ULA)", 1, 256),
            "spacing_wavelengths": Field(
                "float", 0.5, "element spacing d_V = d_H [lambda]", 0.0, 4.0, exclusive_minimum=True
            ),
            "tilt_deg": Field(
                "float", tilt_deg, "electrical tilt, positive below the horizon [deg]", -90, 90
            ),
        },
        "element": {
            "g_max_dbi": Field("float", 8.0, "element peak gain [dBi] (TR 38.901 Table 7.3-1)"),
            "beamwidth_deg": Field(
                "float",
                65.0,
                "3 dB beamwidth, both planes [deg]",
                0.0,
                360.0,
                exclusive_minimum=True,
            ),
            "side_lobe_db": Field("float", 30.0, "vertical side-lobe level SLA_V [dB]", 0.0),
            "front_back_db": Field("float", 30.0, "front-to-back ratio A_max [dB]", 0.0),
        },
    }


SCHEMA: Schema = {
    "name": Field("str", "custom", "environment name (used in file names)"),
    "description": Field("str", "", "free text"),
    "seed": Field("int", 0, "city seed: buildings and Monte Carlo streams", 0, 2**63 - 1),
    "area_m": Field(
        "float", 1000.0, "side L of the square area [m]", 0.0, 100_000.0, exclusive_minimum=True
    ),
    "altitude_m": Field(
        "float", 100.0, "UAV flight altitude [m]", 22.5, 300.0, exclusive_minimum=True
    ),
    "cell_size_m": Field("float", 10.0, "grid cell side [m]", 0.0, 1000.0, exclusive_minimum=True),
    "city": {
        "alpha": Field(
            "float", 0.3, "ITU-R P.1410 built-up fraction", 0.0, 0.95, exclusive_minimum=True
        ),
        "beta": Field("float", 500.0, "buildings per km^2", 0.0, 100_000.0, exclusive_minimum=True),
        "gamma_m": Field(
            "float", 15.0, "Rayleigh height scale [m]", 0.0, 500.0, exclusive_minimum=True
        ),
        "height_cap_m": Field(
            "float",
            90.0,
            "heights clipped here [m]; null keeps tall buildings as no-fly cells",
            0.0,
            exclusive_minimum=True,
            nullable=True,
        ),
        "jitter": Field("bool", False, "random offset of each footprint inside its pitch cell"),
    },
    "sites": {
        "height_m": Field(
            "float", 25.0, "BS height, all sites [m]", 0.0, 300.0, exclusive_minimum=True
        ),
        "sector_azimuths_deg": Field(
            "floats", [30.0, 150.0, 270.0], "sector boresights from +x [deg]"
        ),
        "positions_m": Field("points", [[500.0, 500.0]], "site positions [[x, y], ...] [m]"),
    },
    "bands": {
        "sub6": _band(
            frequency_ghz=2.0,
            bandwidth_mhz=10.0,
            tx_power_dbm=36.0,
            noise_dbm=None,
            path_loss="uma_av",
            fading_los=_fading("rician", k_db=15.0),
            fading_nlos=_fading("rayleigh"),
            array="ula",
            n_vertical=8,
            n_horizontal=1,
            tilt_deg=10.0,
        ),
        "mmwave": _band(
            frequency_ghz=28.0,
            bandwidth_mhz=100.0,
            tx_power_dbm=30.0,
            noise_dbm=-90.0,
            path_loss="power_law",
            fading_los=_fading("nakagami", m=3.0),
            fading_nlos=_fading("nakagami", m=3.0),
            array="upa",
            n_vertical=8,
            n_horizontal=8,
            tilt_deg=-10.0,
        ),
    },
    "map": {
        "samples": Field("int", 5000, "fading samples J per cell", 1, 10_000_000),
        "sinr_threshold_db": Field("float", 0.0, "outage when SINR is below this [dB]"),
        "outage_threshold": Field(
            "float", 0.9, "radio failure when P_out >= this", 0.0, 1.0, exclusive_minimum=True
        ),
        "association": Field(
            "str",
            "max_sinr",
            "max_sinr (instantaneous) or min_outage",
            choices=("max_sinr", "min_outage"),
        ),
        "noise": Field("bool", True, "include noise (SINR); false gives SIR"),
        "adaptive": Field("bool", True, "stop sampling early in cells far from the threshold"),
        "adaptive_min_samples": Field("int", 256, "first adaptive check [samples]", 16),
        "adaptive_margin": Field(
            "float", 0.05, "P_out band around the threshold kept at full J", 0.0
        ),
        "adaptive_z": Field("float", 4.0, "standard errors of safety beyond the band", 0.0),
        "adaptive_se": Field("float", 0.005, "stop once the standard error is this small", 0.0),
    },
    "mission": {
        "goal_m": Field("floats", [700.0, 800.0], "goal centre q_F = [x, y] [m]"),
        "goal_half_width_m": Field(
            "float", 30.0, "goal square: abs(x - x_F) <= w and abs(y - y_F) <= w [m]", 0.0
        ),
        "step_m": Field(
            "float", 10.0, "distance of one move, V dt [m]", 0.0, exclusive_minimum=True
        ),
        "max_steps": Field("int", 100, "N_max: steps before truncation", 1, 100_000),
        "failure_budget": Field(
            "int", 10, "d_th: failures allowed for a success", 0, MAX_FAILURE_BUDGET
        ),
        "move_penalty": Field("float", 0.5, "cost of every move", 0.0),
        "failure_penalty": Field(
            "float", 1.0, "lambda_d: reward weight of a failure (unconstrained agents)", 0.0
        ),
        "directions": Field("int", 4, "4 (axis moves) or 8 (plus diagonals)", 4, 8),
        "terminate_on_violation": Field("bool", False, "end the episode when failures exceed d_th"),
    },
    "evaluation": {
        "episodes": Field("int", 500, "evaluation episodes (fixed starts)", 1, MAX_EVAL_EPISODES),
        "seed": Field("int", 20220501, "seed of the fixed evaluation starts", 0, 2**63 - 1),
    },
}

# Sections that determine the maps; their resolved values form the cache key.
MAP_SECTIONS = ("seed", "area_m", "altitude_m", "cell_size_m", "city", "sites", "bands", "map")


def defaults(schema: Schema = SCHEMA) -> dict[str, Any]:
    """The fully resolved default configuration (a fresh, mutable copy)."""
    out: dict[str, Any] = {}
    for key, node in schema.items():
        if isinstance(node, Field):
            value = node.default
            out[key] = (
                [list(v) for v in value]
                if node.kind == "points"
                else (list(value) if isinstance(value, list) else value)
            )
        else:
            out[key] = defaults(node)
    return out


def markdown_table(schema: Schema = SCHEMA, prefix: str = "") -> list[str]:
    """Rows of the schema table for docs/scenario-schema.md."""
    rows: list[str] = []
    for key, node in schema.items():
        path = f"{prefix}{key}"
        if isinstance(node, Field):
            rng = []
            if node.minimum is not None:
                rng.append(("> " if node.exclusive_minimum else ">= ") + f"{node.minimum:g}")
            if node.maximum is not None:
                rng.append(f"<= {node.maximum:g}")
            if node.choices:
                rng.append(" / ".join(node.choices))
            if node.nullable:
                rng.append("or null")
            default = "null" if node.default is None else repr(node.default).replace("'", "")
            rows.append(f"| `{path}` | {node.kind} | {default} | {', '.join(rng)} | {node.doc} |")
        else:
            rows.extend(markdown_table(node, path + "."))
    return rows


if __name__ == "__main__":  # pragma: no cover - doc helper
    print("| key | type | default | allowed | meaning |")
    print("|---|---|---|---|---|")
    print("\n".join(markdown_table()))
