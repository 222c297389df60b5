from __future__ import annotations

import pytest

from spnkit_dgsm.baselines.toy import toy_dataset


@pytest.fixture(scope="session")
def toy():
    """Four known classes on three floors, 12 places each (144 places)."""
    return toy_dataset(12, floors=(1, 2, 3), seed=0)


@pytest.fixture(scope="session")
def toy_novel():
    """Disc-shaped 'kitchens' on floor 3: clearly unlike the rectangular known rooms."""
    return toy_dataset(10, classes=("kitchen",), floors=(3,), seed=1)
