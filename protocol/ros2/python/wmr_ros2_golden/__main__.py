"""Command line: `python -m wmr_ros2_golden generate DIR` | `decode DIR [--values FILE]`.

- `generate DIR` writes the golden payloads, `values.json` and `type_hashes.json` into DIR.
- `decode DIR` reads `DIR/<name>.cdr` for every golden name with rosbags, prints the decoded
  values as JSON (`{name: value}`) on stdout and exits 1 if any differs from the golden value
  (or from `--values FILE`, a `values.json`), naming which.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import VALUES, decode, generate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="wmr-ros2-golden", description=__doc__)
    sub = parser.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="write golden payloads and hashes")
    g.add_argument("dir", type=Path)
    d = sub.add_parser("decode", help="decode DIR/<name>.cdr with rosbags and compare")
    d.add_argument("dir", type=Path)
    d.add_argument("--values", type=Path, default=None)
    args = parser.parse_args(argv)

    if args.cmd == "generate":
        generate(args.dir)
        return 0

    if args.values is not None:
        expected = {
            n: (m["type"], m["value"])
            for n, m in json.loads(args.values.read_text())["messages"].items()
        }
    else:
        expected = VALUES
    decoded = {}
    bad = []
    for name, (typename, value) in expected.items():
        path = args.dir / f"{name}.cdr"
        try:
            got = decode(typename, path.read_bytes())
        except Exception as exc:  # noqa: BLE001 - reported, then exit 1
            bad.append(f"{name}: rosbags could not decode {path}: {exc}")
            continue
        decoded[name] = got
        if got != value:
            bad.append(f"{name}: rosbags decoded {got!r}, expected {value!r}")
    json.dump(decoded, sys.stdout)
    sys.stdout.write("\n")
    for line in bad:
        print(line, file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
