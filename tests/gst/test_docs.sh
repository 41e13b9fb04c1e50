#!/usr/bin/env bash
# The docs say what is so: docs/embedding.md quotes the example programs as
# they are, docs/usage.md's properties table has a row for every property of
# the element, and what usage.md says about arrays from Python holds.
#
#   test_docs.sh SOURCE_ROOT PYTHON
set -u
root=$1
python=$2
"$python" - "$root" <<'PY'
import re, subprocess, sys

root = sys.argv[1]
failures = []
doc = open(f"{root}/docs/embedding.md").read()
for path in ("examples/embed.c", "examples/embed.py"):
    m = re.search(r"<!-- file: %s -->\n```\w*\n(.*?)```" % re.escape(path), doc, re.S)
    if not m:
        failures.append(f"docs/embedding.md does not quote {path}")
    elif m.group(1) != open(f"{root}/{path}").read():
        failures.append(f"docs/embedding.md quotes an old {path}")

usage = open(f"{root}/docs/usage.md").read()
inspect = subprocess.run(["gst-inspect-1.0", "aamfaceswap"], capture_output=True, text=True).stdout
props = re.findall(r"^  ([a-z][a-z-]*) +:", inspect.split("Element Properties:")[-1], re.M)
if not props:
    failures.append("gst-inspect-1.0 aamfaceswap lists no properties")
for p in props:
    if p in ("name", "parent"):
        continue
    if not re.search(r"^\| `%s` \|" % re.escape(p), usage, re.M):
        failures.append(f"docs/usage.md has no table row for {p}")

import gi
gi.require_version("Gst", "1.0")
from gi.repository import Gst
Gst.init(None)
swap = Gst.ElementFactory.make("aamfaceswap")
swap.set_property("landmark-weights", Gst.ValueArray([1.0] * 68))
if len(swap.get_property("landmark-weights")) != 68:
    failures.append("an array of floats from Python is not taken")

for f in failures:
    print("FAIL:", f)
print("checked", len(props), "properties and 2 quoted programs")
sys.exit(1 if failures else 0)
PY
