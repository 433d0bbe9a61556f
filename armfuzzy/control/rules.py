"""The fuzzy systems of the thesis, as data in one place.

FSMC (thesis section 4.3, Table 4.1)
    u_f(s, ṡ): inputs s and ṡ scaled into [−1, 1] and clipped; 7 sets each, output on [−1, 1].
AFSMC supervisor (thesis section 4.4, Fig. 4.8)
    K_f(e, ė): inputs e [rad] and ė [rad/s] on [−0.01, 0.01] (clipped), output gain on
    [4000, 7500]. The thesis shows this rule base only as a surface; armfuzzy's default is the one
    of the public implementation of Amer, Sallam & Elawady (2011), which the thesis's section 4.4
    follows: with 0-based set indices i (for e) and j (for ė), output index = 3 + |i−3| − |j−3|:
    largest gain for large |e| with small ė (push hard), smallest for small e moving fast (ease
    off before overshoot), mid-range at the origin. ``"symmetric"`` (index = min(6, |i−3| + |j−3|))
    is the second preset. Any (7, 7) table of labels or indices can replace them.

The tables below are printed by :func:`print_tables` (``python -m armfuzzy.control.rules``) exactly
as used.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from .fuzzy import FuzzyVariable, MamdaniSystem

LABELS = ("NB", "NM", "NS", "Z", "PS", "PM", "PB")

#: Thesis Table 4.1 — rows: S, columns: Ṡ (NB … PB); entries: u_f.
FSMC_RULES: tuple[tuple[str, ...], ...] = (
    ("NB", "NB", "NB", "NB", "NM", "NS", "Z"),
    ("NB", "NB", "NB", "NM", "NS", "Z", "PS"),
    ("NB", "NB", "NM", "NS", "Z", "PS", "PM"),
    ("NB", "NM", "NS", "Z", "PS", "PM", "PB"),
    ("NM", "NS", "Z", "PS", "PM", "PB", "PB"),
    ("NS", "Z", "PS", "PM", "PB", "PB", "PB"),
    ("Z", "PS", "PM", "PB", "PB", "PB", "PB"),
)

#: Labels of the K_f output sets, smallest gain first.
GAIN_LABELS = ("VS", "S", "MS", "M", "MB", "B", "VB")

#: Universe of the supervisor's inputs e [rad] and ė [rad/s] and of its output K_f.
SUPERVISOR_INPUT_RANGE = (-0.01, 0.01)
SUPERVISOR_GAIN_RANGE = (4000.0, 7500.0)


def afsmc_rule_indices(preset: str = "amer2011") -> np.ndarray:
    """The (7, 7) K_f rule table as output set indices; rows e, columns ė."""
    i, j = np.meshgrid(np.arange(7), np.arange(7), indexing="ij")
    if preset == "amer2011":
        return 3 + np.abs(i - 3) - np.abs(j - 3)
    if preset == "symmetric":
        return np.minimum(6, np.abs(i - 3) + np.abs(j - 3))
    raise InputError(f"unknown AFSMC supervisor preset {preset!r}; valid: amer2011, symmetric")


AFSMC_RULE_PRESETS = ("amer2011", "symmetric")


def fsmc_system(
    scale_s: float = 1.0,
    scale_sdot: float = 1.0,
    *,
    defuzzifier: str = "exact",
    n_samples: int = 101,
    backend: str = "auto",
) -> MamdaniSystem:
    """The FSMC system u_f(s, ṡ) of thesis Table 4.1; ``scale_*`` map s, ṡ into [−1, 1]."""
    s = FuzzyVariable.uniform("S", -1.0, 1.0, LABELS)
    sdot = FuzzyVariable.uniform("Sdot", -1.0, 1.0, LABELS)
    u = FuzzyVariable.uniform("u_f", -1.0, 1.0, LABELS)
    return MamdaniSystem(
        (s, sdot),
        u,
        np.array(FSMC_RULES, dtype=object),
        (scale_s, scale_sdot),
        defuzzifier,
        n_samples,
        name="FSMC u_f(s, sdot)",
        backend=backend,
    )


def afsmc_supervisor(
    preset: str | np.ndarray = "amer2011",
    *,
    scale_e: float = 1.0,
    scale_edot: float = 1.0,
    gain_range: tuple[float, float] = SUPERVISOR_GAIN_RANGE,
    input_range: tuple[float, float] = SUPERVISOR_INPUT_RANGE,
    defuzzifier: str = "exact",
    n_samples: int = 101,
    backend: str = "auto",
) -> MamdaniSystem:
    """The AFSMC supervisory system K_f(e, ė) (e in rad, ė in rad/s, K_f in N m).

    ``preset`` names a rule base (``"amer2011"``, ``"symmetric"``) or is a (7, 7) table.
    """
    table = (
        afsmc_rule_indices(preset) if isinstance(preset, str) else np.asarray(preset, dtype=object)
    )
    e = FuzzyVariable.uniform("E", *input_range, LABELS)
    edot = FuzzyVariable.uniform("Edot", *input_range, LABELS)
    gain = FuzzyVariable.uniform("K_f", *gain_range, GAIN_LABELS)
    return MamdaniSystem(
        (e, edot),
        gain,
        table,
        (scale_e, scale_edot),
        defuzzifier,
        n_samples,
        name="AFSMC supervisor K_f(e, edot)",
        backend=backend,
    )


def print_tables() -> str:
    """Both rule tables as Markdown, exactly as the default systems use them."""
    text = (
        "FSMC u_f(s, sdot), thesis Table 4.1:\n\n"
        + fsmc_system().rule_table_text()
        + "\n\nAFSMC supervisor K_f(e, edot), preset amer2011 (index 3 + |i-3| - |j-3|):\n\n"
        + afsmc_supervisor().rule_table_text()
        + "\n\nAFSMC supervisor K_f(e, edot), preset symmetric (index min(6, |i-3| + |j-3|)):\n\n"
        + afsmc_supervisor("symmetric").rule_table_text()
    )
    return text


if __name__ == "__main__":
    print(print_tables())
