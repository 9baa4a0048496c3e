#!/usr/bin/env python3
"""Size limits of the code under services/: no function over 80 lines, no file over 500.

Counted on rustfmt-formatted sources: a function runs from its `fn` line to the closing brace
at the same indentation; a file's size is its lines before its `#[cfg(test)]` module (unit
tests aside); files under a `tests/` or `benches/` directory are not counted.

Code that is over a limit today is listed in scripts/size-allowlist.txt with its size: the
check fails when anything new goes over, or a listed item grows. When a listed item shrinks
under the limit, its line must go (the check says so): the list only ever gets shorter.

Usage: scripts/check_sizes.py [--write-allowlist]
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
ROOTS = ["services"]
MAX_FN_LINES = 80
MAX_FILE_LINES = 500
ALLOWLIST = REPO / "scripts/size-allowlist.txt"

FN = re.compile(r"^(\s*)(?:pub(?:\([a-z]+\))?\s+)?(?:const\s+)?(?:async\s+)?(?:unsafe\s+)?fn\s+(\w+)")


def sources() -> list[Path]:
    out = []
    for root in ROOTS:
        for p in sorted((REPO / root).rglob("*.rs")):
            rel = p.relative_to(REPO)
            if any(part in ("tests", "benches", "target") for part in rel.parts):
                continue
            out.append(p)
    return out


def measure(p: Path) -> dict[str, int]:
    """Every item over its limit in `p`: {"file" | "fn NAME@LINE"-less key: lines}."""
    lines = p.read_text().splitlines()
    body = lines
    for k, l in enumerate(lines):
        if l.strip() == "#[cfg(test)]":
            body = lines[:k]
            break
    rel = str(p.relative_to(REPO))
    found = {}
    if len(body) > MAX_FILE_LINES:
        found[rel] = len(body)
    for k, l in enumerate(body):
        m = FN.match(l)
        if not m or l.rstrip().endswith(";"):
            continue
        indent, name = m.group(1), m.group(2)
        end = None
        for j in range(k + 1, len(body)):
            if body[j] == indent + "}":
                end = j
                break
            if body[j].startswith(indent + "}") and body[j].strip() in ("}", "},"):
                end = j
                break
        if end is None:
            continue
        n = end - k + 1
        if n > MAX_FN_LINES:
            key = f"{rel}::{name}"
            found[key] = max(found.get(key, 0), n)
    return found


def main() -> int:
    now: dict[str, int] = {}
    for p in sources():
        now.update(measure(p))
    if "--write-allowlist" in sys.argv:
        ALLOWLIST.write_text(
            "# Over the size limits of scripts/check_sizes.py today; the list only shrinks.\n"
            + "".join(f"{k} {v}\n" for k, v in sorted(now.items()))
        )
        print(f"wrote {len(now)} items to {ALLOWLIST.relative_to(REPO)}")
        return 0
    allowed = {}
    for l in ALLOWLIST.read_text().splitlines() if ALLOWLIST.exists() else []:
        if l.strip() and not l.startswith("#"):
            k, v = l.rsplit(" ", 1)
            allowed[k] = int(v)
    bad = []
    for k, v in sorted(now.items()):
        limit = MAX_FILE_LINES if "::" not in k else MAX_FN_LINES
        if k not in allowed:
            bad.append(f"{k}: {v} lines, over the limit of {limit}")
        elif v > allowed[k]:
            bad.append(f"{k}: grew from {allowed[k]} to {v} lines (limit {limit})")
    for k in sorted(set(allowed) - set(now)):
        bad.append(f"{k}: now within its limit: take its line out of {ALLOWLIST.name}")
    print(
        f"sizes: {len(now)} items over the limits ({MAX_FN_LINES}-line functions, "
        f"{MAX_FILE_LINES}-line files under {', '.join(ROOTS)}/), {len(allowed)} allowed"
    )
    for b in bad:
        print("  " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
