"""Helpers shared by the benchmarks: timing a command, the blade's extent."""
import gzip
import json
import os
import shutil
import re
import struct
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
BLADE = os.path.join(HERE, "..", "tests", "data", "geometry", "turbine_blade_vtk.stl.gz")


def timed(cmd):
    """Runs CMD under GNU time; returns (wall s, cpu s, peak RSS bytes)."""
    out = subprocess.run(["/usr/bin/time", "-v"] + cmd, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)
    if out.returncode != 0:
        sys.exit("benchmark command failed: %s\n%s" % (" ".join(cmd), out.stderr[-2000:]))
    def field(name):
        return re.search(re.escape(name) + r":\s*(.+)", out.stderr).group(1).strip()
    wall = field("Elapsed (wall clock) time (h:mm:ss or m:ss)").split(":")
    wall_s = sum(float(x) * 60 ** i for i, x in enumerate(reversed(wall)))
    cpu = float(field("User time (seconds)")) + float(field("System time (seconds)"))
    rss = int(field("Maximum resident set size (kbytes)")) * 1024
    return wall_s, cpu, rss


def largest_extent(stl_path):
    data = open(stl_path, "rb").read()
    n = struct.unpack_from("<I", data, 80)[0]
    lo, hi = [1e300] * 3, [-1e300] * 3
    for i in range(n):
        v = struct.unpack_from("<9f", data, 84 + 50 * i + 12)
        for k in range(3):
            for a in range(3):
                lo[a] = min(lo[a], v[3 * k + a])
                hi[a] = max(hi[a], v[3 * k + a])
    return max(hi[a] - lo[a] for a in range(3)), n


def unpack_blade(work):
    """The shipped blade, uncompressed into WORK (both tools read the same STL);
    returns (path, largest extent, triangle count)."""
    stl = os.path.join(work, "blade.stl")
    with gzip.open(BLADE, "rb") as src, open(stl, "wb") as dst:
        shutil.copyfileobj(src, dst)
    extent, triangles = largest_extent(stl)
    return stl, extent, triangles


def publish(text, rows, args, work):
    """Prints TEXT (the result tables), writes it to args.markdown and ROWS to
    args.json when given, and removes the scratch folder WORK unless args.workdir
    or args.keep asked to keep it."""
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text + "\n")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1, default=float)
    if args.workdir or getattr(args, "keep", False):
        print("cases kept in %s" % work, file=sys.stderr)
    else:
        shutil.rmtree(work)
