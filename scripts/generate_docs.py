"""Write the generated parts of the docs from the code they describe.

Today: the integrator table (README.md and docs/design.md, between
``<!-- integrators:begin -->`` and ``<!-- integrators:end -->``), from the registry
``core.paths.integrators.METHODS``. ``--check`` only reports stale files (exit status 1);
tests/test_architecture.py runs it.

    .venv/bin/python scripts/generate_docs.py [--check]
"""
from __future__ import annotations

import os
import re
import sys

from symplectic_raytracing.core.paths import integrators

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = ("README.md", os.path.join("docs", "design.md"))
BLOCK = re.compile(r"(<!-- integrators:begin -->\n).*?(<!-- integrators:end -->)", re.S)


def render(text: str) -> str:
    return BLOCK.sub(lambda m: m.group(1) + integrators.markdown_table() + "\n" + m.group(2),
                     text)


def main(argv: list[str]) -> int:
    check = "--check" in argv
    stale = []
    for name in FILES:
        path = os.path.join(ROOT, name)
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        if not BLOCK.search(text):
            print(f"{name}: no integrators block", file=sys.stderr)
            return 1
        new = render(text)
        if new != text:
            stale.append(name)
            if not check:
                with open(path, "w", encoding="utf-8") as fh:
                    fh.write(new)
    if check and stale:
        print("stale generated docs: " + ", ".join(stale)
              + " (run .venv/bin/python scripts/generate_docs.py)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
