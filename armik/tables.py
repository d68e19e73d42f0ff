"""Results as tidy tables (pandas DataFrames): one row per iteration of a solve or per time step of a
simulated reach, one column per quantity, the unit in the column's name.

    >>> r = armik.solve(arm, (0.5, 0.5), q0=np.radians([10, 20, 30]))
    >>> r.to_frame()[["iteration", "shoulder_deg", "distance_m"]]
    >>> armik.simulate_reach(arm, (0.5, 0.5)).to_frame().to_csv("reach.csv", index=False)

Column names: `<joint>_deg` (joint angle, degrees), `<joint>_deg_per_s`, `<joint>_torque_Nm`,
`endpoint_x_m` (and `_y_m`, `_z_m`), `distance_m`, `sigma_min_m_per_rad`, `orientation_error_rad`,
`time_s`. Angles are converted from the results' radians to degrees; everything else keeps its unit.

pandas is an optional extra: `pip install "armik[analysis]"`. Without it `to_frame` raises
`ArmikError` naming the extra. This module imports no other armik module (it builds from arrays), so
that the result classes can call it without an import cycle.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from armik.errors import ArmikError

AXES = ("x", "y", "z")


def pandas() -> Any:
    """The pandas module, or ArmikError naming the extra that installs it.

    Returns:
        The imported `pandas` module.

    Raises:
        ArmikError: when pandas is not installed.
    """
    try:
        import pandas as pd
    except ImportError:
        raise ArmikError('tables need pandas: pip install "armik[analysis]" (or pip install pandas)') from None
    return pd


def joint_columns(names: Sequence[str], n: int, suffix: str) -> list[str]:
    """Column names `<joint><suffix>` for n joints (`q0`, `q1`, ... when no names are given).

    Args:
        names: the joint names (may be empty).
        n: the number of joints.
        suffix: the unit suffix, e.g. "_deg".

    Returns:
        n column names.
    """
    names = list(names) if len(names) == n else [f"q{j}" for j in range(n)]
    return [f"{jn}{suffix}" for jn in names]


def vector_columns(prefix: str, unit: str) -> list[str]:
    """`<prefix>_x_<unit>`, `_y_`, `_z_`: the columns of a 3-vector.

    Args:
        prefix: e.g. "endpoint".
        unit: e.g. "m".

    Returns:
        Three column names.
    """
    return [f"{prefix}_{a}_{unit}" for a in AXES]


def frame(columns: Mapping[str, Any], constants: Mapping[str, Any] | None = None) -> Any:
    """A DataFrame from named columns (arrays of one length; (rows, k) arrays are given as k names).

    Args:
        columns: name -> (rows,) array, or a tuple of names -> (rows, k) array.
        constants: name -> one value repeated on every row (method, status, ...), placed first.

    Returns:
        The pandas DataFrame, columns in the given order (constants first).
    """
    pd = pandas()
    data: dict[str, Any] = {}
    rows = None
    for key, values in columns.items():
        a = np.asarray(values)
        rows = len(a) if rows is None else rows
        if isinstance(key, tuple):
            for j, name in enumerate(key):
                data[name] = a[:, j]
        else:
            data[key] = a
    out: dict[str, Any] = {k: [v] * (rows or 0) for k, v in (constants or {}).items()}
    out.update(data)
    return pd.DataFrame(out)
