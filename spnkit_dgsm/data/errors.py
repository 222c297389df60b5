"""The one error type of the data loaders (datasets, CARMEN logs, ROS bags and maps, CSVs)."""

from __future__ import annotations

__all__ = ["MAX_MAP_CELLS", "DatasetError", "check_map_cells"]

#: most cells of a map built or read from user files (e.g. 350 m x 350 m at 5 cm);
#: raise it with the ``max_cells`` keyword of the loaders
MAX_MAP_CELLS = 50_000_000


class DatasetError(ValueError):
    """A data file is missing pieces, corrupt, truncated or not of the expected kind.

    The message starts with the file name and says what was expected.
    """


def check_map_cells(rows: float, cols: float, where: str, max_cells: int | None = None) -> None:
    """Refuse a map of ``rows x cols`` cells above ``max_cells`` (default MAX_MAP_CELLS)."""
    limit = MAX_MAP_CELLS if max_cells is None else int(max_cells)
    cells = float(rows) * float(cols)
    if not cells <= limit:
        raise DatasetError(
            f"{where}: the map would have {rows:,.0f} x {cols:,.0f} = {cells:,.0f} cells, over "
            f"the limit of {limit:,} (max_cells); check for a far-away or non-finite pose, or "
            "raise it with max_cells=...")
