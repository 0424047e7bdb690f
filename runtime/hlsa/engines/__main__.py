"""`python -m hlsa.engines`: compile the compiled engine's kernels ahead of time (numba's
cache), at install or image build, so that a run's first use does not wait for them."""

from __future__ import annotations

import sys

from .compiled import available, main

if __name__ == "__main__":  # pragma: no cover - the command
    if not available():
        sys.exit("hlsa: the compiled engine needs numba: pip install 'grammarc[compiled]'")
    main(lambda line: print(line, flush=True))
