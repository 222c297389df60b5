"""Run the ```python blocks of every docs/*.md file, in order, one namespace per file.

A doc can opt out with a line ``<!-- doc-test: skip -->`` (say why next to it).
Each file runs in a fresh temporary working directory.
"""

import re
import warnings
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"
FILES = sorted(DOCS.glob("*.md"))
BLOCK = re.compile(r"^```python[^\n]*\n(.*?)^```", re.DOTALL | re.MULTILINE)


def python_blocks(text: str) -> list[str]:
    """The code of every fenced ```python block, in order."""
    return BLOCK.findall(text)


@pytest.mark.parametrize("doc", FILES, ids=[f.name for f in FILES])
def test_doc_python_blocks_run(doc, monkeypatch, tmp_path):
    text = doc.read_text(encoding="utf-8")
    if "<!-- doc-test: skip -->" in text:
        pytest.skip(f"{doc.name} opts out of the doc runner")
    blocks = python_blocks(text)
    if not blocks:
        pytest.skip(f"{doc.name} has no python blocks")
    monkeypatch.chdir(tmp_path)
    ns = {"__name__": f"docs_{doc.stem}"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i, code in enumerate(blocks):
            exec(compile(code, f"{doc.name}[block {i}]", "exec"), ns)  # noqa: S102


def test_quickstart_exists_and_has_code():
    text = (DOCS / "quickstart.md").read_text(encoding="utf-8")
    assert len(python_blocks(text)) >= 4


def test_block_extraction():
    text = "a\n```python\nx = 1\n```\n```bash\nls\n```\n```python\ny = 2\n```\n"
    assert python_blocks(text) == ["x = 1\n", "y = 2\n"]
