"""Structure passes: pruning small weights and collapsing redundant nodes."""

from .prune import PruneReport, prune, prune_edges
from .simplify import CollapseReport, collapse, parent_counts

__all__ = ["CollapseReport", "PruneReport", "collapse", "parent_counts", "prune", "prune_edges"]
