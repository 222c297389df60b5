"""Run a snippet in a subprocess under an address-space cap (a regression fails, not swaps)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

PRELUDE = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, ({cap}, {cap}))
"""

#: generous enough for numpy + numba imports, far below the allocations the inputs ask for
DEFAULT_CAP_MB = 1500


def run_capped(code: str, cap_mb: int = DEFAULT_CAP_MB, timeout: float = 300.0,
               cwd: str | None = None) -> subprocess.CompletedProcess:
    """Run ``code`` with ``python -c`` under ``RLIMIT_AS = cap_mb`` MiB; returns the process."""
    cap = cap_mb * 2**20
    src = PRELUDE.format(cap=cap) + textwrap.dedent(code)
    return subprocess.run([sys.executable, "-c", src], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def outcome(proc: subprocess.CompletedProcess) -> str:
    """One line: the last stderr line (the exception) or the last stdout line."""
    err = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    out = [ln for ln in proc.stdout.strip().splitlines() if ln.strip()]
    if proc.returncode != 0 and err:
        return f"rc={proc.returncode}: {err[-1][:300]}"
    return f"rc={proc.returncode}: {(out[-1] if out else '')[:300]}"
