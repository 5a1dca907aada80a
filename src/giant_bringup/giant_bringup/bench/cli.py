"""``giant_bench``: print benchmark figures as one JSON object.

Sections are discovered through the ``giant_bench.sections`` entry-point group, so a package
can contribute a section without this runner depending on it. ``giant_bench`` alone runs
every section and merges them; ``giant_bench sim planner`` runs the named ones. A section
whose function has ``in_default = False`` (a long one, e.g. the 30-minute ``faults`` soak)
runs only when named. The object carries a ``provenance`` stamp (CPU model and flags, load,
date, commit, versions, command: :func:`giant_common.provenance.stamp`), so a figure copied
from the file can always say where and from which code it was measured.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from importlib.metadata import entry_points

from giant_common.atomic import write_text
from giant_common.provenance import stamp


def sections() -> dict:
    return {ep.name: ep for ep in entry_points(group="giant_bench.sections")}


def in_default(ep) -> bool:
    """Whether ``giant_bench`` without names runs this section (a broken one: yes, so that
    its error shows)."""
    try:
        return bool(getattr(ep.load(), "in_default", True))
    except Exception:  # noqa: BLE001 - reported when the section runs
        return True


def main(argv: list[str] | None = None) -> int:
    found = sections()
    ap = argparse.ArgumentParser(prog="giant_bench", description=__doc__)
    ap.add_argument("names", nargs="*", help=f"sections to run (default: every one of "
                    f"{sorted(found)} not marked in_default = False)")
    ap.add_argument("--json", help="also write the merged JSON to this file")
    args = ap.parse_args(argv)
    names = args.names or sorted(n for n, ep in found.items() if in_default(ep))
    unknown = [n for n in names if n not in found]
    if unknown:
        print(f"giant_bench: unknown section(s) {unknown}; available: {sorted(found)}",
              file=sys.stderr)
        return 2
    # Stamped before the sections run: the load average then is the other processes' alone.
    merged: dict = {"provenance": stamp(None if argv is None else ["giant_bench", *argv])}
    failed = []
    for name in names:
        try:
            merged.update(found[name].load()())
        except Exception:  # a broken section must not hide the others' figures
            traceback.print_exc()
            failed.append(name)
    text = json.dumps(merged, indent=2)
    print(text)
    if args.json:
        write_text(args.json, text + "\n")
    if failed:
        print(f"giant_bench: section(s) failed: {failed}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
