"""Coverage-guided fuzzing of the `.hgd` checker with atheris (optional: `pip install -e
'.[fuzz]'`; not part of the test suite).

    python tests/fuzz/atheris_hgd.py [atheris/libFuzzer options, e.g. -max_total_time=600]

Each input goes through the same target as the suite's fuzzing
(tests/fuzz/harness.py: check, render, and for a sound machine compile and a
JSON round trip); anything that is not the project's own answer is a crash,
which libFuzzer writes to a crash-* file to keep as a regression case in
tests/fuzz/fixtures. The seed corpus is every spec and golden file.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path


def main() -> None:
    import atheris  # imported here: the test suite imports this module without it

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    with atheris.instrument_imports():  # coverage of the compiler and the runtime
        import harness
        import hlsa

        import grammarc
        import grammarc.render
    assert grammarc and hlsa

    corpus = Path(tempfile.mkdtemp(prefix="hgd-corpus-"))
    for i, seed in enumerate(harness.hgd_corpus()):
        (corpus / f"seed{i}.hgd").write_bytes(seed)
    atheris.Setup([*sys.argv, str(corpus)], harness.target_hgd)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
