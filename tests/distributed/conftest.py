# No __init__.py here on purpose: a package named "distributed" under tests/ would
# shadow the real dask.distributed package.
from _dask_helpers import client  # noqa: F401  (module-scoped LocalCluster fixture)
