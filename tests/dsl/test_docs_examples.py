"""The python code blocks of the DSL, tutorial and plugin docs run without error.

Each block runs in a fresh namespace (the blocks are self-contained).
"""

import re
import warnings
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"
BLOCKS = [(doc, i, code) for doc in ("dsl.md", "config_tutorial.md", "plugins.md")
          for i, code in enumerate(re.findall(r"```python\n(.*?)```",
                                              (DOCS / doc).read_text(), re.DOTALL))]


@pytest.mark.parametrize("doc,i,code", BLOCKS, ids=[f"{d}[{i}]" for d, i, _ in BLOCKS])
def test_doc_block_runs(doc, i, code, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        exec(compile(code, f"{doc}[{i}]", "exec"), {"__name__": f"docs_{i}"})  # noqa: S102
