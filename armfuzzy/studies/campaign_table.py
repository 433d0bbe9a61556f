"""The robustness campaign's table: its columns (one row per run) and the statistics read from it
that other studies share (the adaptation study's paired ratios)."""

from __future__ import annotations

#: The controllers of the campaign, in table order.
CAMPAIGN_CONTROLLERS = ("smc", "fsmc", "afsmc", "asmc", "pid", "ctc")
#: The families of the campaign, in table order (see the module docstring).
FAMILIES = (
    "disturbance-payload",
    "mass-change",
    "model-error",
    "sinusoid",
    "rest-to-rest",
    "step",
    "impulse",
    "sine-disturbance",
    "tool-mass",
    "initial-offset",
)
#: Indices the sweep computes per run.
SWEEP_INDICES = ("itae", "rmse", "peak_error", "settling_time", "chattering", "saturation_fraction")
#: Indices computed here from the time series.
SERIES_INDICES = ("recovery_time", "kf_min_seen", "kf_max_seen", "kf_range_used")
#: Condition columns of the table besides the sweep's parameters.
CONDITION_COLUMNS = (
    "family",
    "scenario",
    "disturbance",
    "tool_mass",
    "initial_offset",
    "sensor_noise",
)
#: The disturbance waveform of each family (``disturbance_scale`` multiplies it; 0 for none).
DISTURBANCES = {
    "disturbance-payload": "disturbance-1",
    "model-error": "disturbance-1",
    "step": "step",
    "impulse": "impulse",
    "sine-disturbance": "sine",
}
PARAMETER_COLUMNS = (
    "disturbance_scale",
    "payload_scale",
    "model_error",
    "reference_amplitude",
    "reference_speed",
)
#: Every column of :attr:`Campaign.table`, in order.
COLUMNS = (
    "run_id",
    "family",
    "scenario",
    "controller",
    "sample",
    "disturbance",
    *PARAMETER_COLUMNS,
    "tool_mass",
    "initial_offset",
    "sensor_noise",
    *SWEEP_INDICES,
    *SERIES_INDICES,
    "diverged",
    "status",
    "error",
)


def paired_ratio(table, a: str = "afsmc", b: str = "fsmc", index: str = "itae"):
    """``index`` of controller ``a`` over ``b`` on the same condition, per condition.

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`Campaign.table`.
    a, b : str
        Controllers.
    index : str
        A column of the table.

    Returns
    -------
    pandas.DataFrame
        The condition columns, ``a``'s and ``b``'s values and ``ratio`` (NaN where either
        diverged).
    """
    keys = ["sample", *PARAMETER_COLUMNS, *CONDITION_COLUMNS]
    left = table[table["controller"] == a][[*keys, index]].rename(columns={index: a})
    right = table[table["controller"] == b][[*keys, index]].rename(columns={index: b})
    merged = left.merge(right, on=keys, how="inner")
    merged["ratio"] = merged[a] / merged[b]
    return merged
