#!/usr/bin/env python3
"""How far a mesh's wall boundary lies from the STL surface it was made from, both ways.

What is measured (all distances exact Euclidean point-to-triangle distances, unsigned, in
world units and in voxels of the distance field):

1. mesh -> STL: the distance from sample points of the mesh's wall to the nearest STL
   triangle. Samples: every node of a wall face, every wall face's centroid (area-weighted
   centroid of its fan triangles) and the midpoint of every wall edge (each edge once).
   This says whether the mesh's boundary stays on the surface (e.g. within half a voxel).
2. STL -> mesh: the distance from every STL vertex (welded, each position once) and every
   STL triangle's centroid to the nearest wall face of the mesh, each polygon face split
   into a fan of triangles about its first node. Large values mean surface the mesh lost:
   rounded edges and corners, filled holes or slots, missing walls.
3. Sharp edges: the STL's feature edges (an edge shared by two triangles whose normals
   differ by more than --feature-angle; a pair whose orientations disagree is compared
   with one normal flipped) sampled at 5 points each (t = 0.1, 0.3, ..., 0.9), with the
   distance of each to the mesh wall: how much the mesh rounds the edges.

Each set gets max, 99th percentile, mean, the number and share of points beyond half a
voxel, and the worst places (up to five, at least three voxels apart) with the nearest
point on the other surface; mesh -> STL is also given per wall zone, STL -> mesh per
`solid NAME` section of an ASCII STL. The feature edges also get the share of edges all
of whose samples are within half a voxel. Only distances are measured, not which side.
Nodes on the surface with faces off it (centroids, midpoints far) mean faces too large
for the surface's curvature, or faces spanning a hole (a lid on a bore).

How: the STL is read with a small numpy reader (ASCII or binary, gzip by the .gz
extension; binary is recognised by its size 84 + 50 n, so a binary header starting with
"solid" is no trap). Vertices are welded by position rounded to 1e-9 of the bounding
box diagonal. The FLUENT file is the ASCII form mesh2fluent writes: node sections (10),
face sections (13; facetype 0 or 5 with a count per face, 3 or 4 without), zone sections
(45) for the names and bc types; binary sections are refused. Wall zones are the face
zones of bc type wall (by default all of them; --zones picks some by name).

Nearest-triangle search: the triangles go into a sparse uniform grid (a cell lists every
triangle within half its diagonal of its centre, a superset of those that touch it;
cells are looked up in a sorted key array). A query point scans Chebyshev rings of cells
around its own (0, 1, 2) and stops once its best distance is below the distance the
scanned cube is guaranteed to cover (r cells plus its distance to its own cell's faces),
skipping cells farther than its best; points left over go to a grid of 4x coarser cells,
up to a grid of a few cells that is scanned until every point is done. So the answer is
exactly the minimum over all triangles, found without all pairs. The point-triangle
distance is the plane distance when the point projects inside the triangle (edge tests
against the normal), else the nearest of the three clamped edge distances; degenerate
triangles fall to the edge distances.

The voxel is --voxel V, or the voxel size of grid 'surface' in --vdb FILE (pyopenvdb);
without either, the voxel columns are left empty.

Usage: /usr/bin/python3 bench/wall_deviation.py MESH.msh SURFACE.stl[.gz]
           [--vdb FIELD.vdb | --voxel V] [--zones NAME,...] [--feature-angle 30]
           [--json OUT.json]
e.g.   mesh2fluent part_layers.lmsh -o part.msh
       /usr/bin/python3 bench/wall_deviation.py part.msh part.stl --vdb part.vdb --json dev.json
The table goes to stdout; the JSON holds every number (world units; *_voxels in voxels),
the worst places, the zone lists, the search's counters and the times.
"""
import sys

sys.dont_write_bytecode = True  # leave no __pycache__ in the source tree

import argparse
import gzip
import json
import math
import os
import re
import time

import numpy as np

SAMPLES_PER_EDGE = 5
WORST_PLACES = 5
PAIR_CHUNK = 100_000  # point-triangle pairs evaluated at once (about 1 kB of temporaries each)


# ----------------------------------------------------------------------------- reading

def read_stl(path):
    """Triangles of an STL file as an (n, 3, 3) float64 array, the solid index of each
    triangle and the solids' names (an ASCII file's `solid NAME` sections; one otherwise)."""
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rb") as f:
        data = f.read()
    stem = os.path.basename(path).split(".")[0]
    if len(data) >= 84:
        n = int.from_bytes(data[80:84], "little")
        if len(data) == 84 + 50 * n:
            rec = np.dtype([("n", "<f4", 3), ("v", "<f4", 9), ("a", "<u2")])
            tris = np.frombuffer(data, rec, count=n, offset=84)["v"]
            return tris.astype(np.float64).reshape(n, 3, 3), np.zeros(n, np.int64), [stem]
    if data.lstrip()[:5].lower() == b"solid":
        vertex = re.compile(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)")
        parts = [(m.group(1).strip().decode("latin-1") or stem, m.group(2)) for m in
                 re.finditer(rb"^[ \t]*solid[ \t]*([^\r\n]*)(.*?)^[ \t]*endsolid", data, re.S | re.M)]
        if not parts:  # no endsolid: the whole file is one solid
            parts = [(stem, data)]
        tris, solid, names = [], [], []
        for name, body in parts:
            vals = vertex.findall(body)
            if len(vals) % 3:
                raise SystemExit("%s: solid %s has %d vertices, not a multiple of 3" % (path, name, len(vals)))
            tris.append(np.array(vals, dtype=np.float64).reshape(-1, 3, 3))
            solid.append(np.full(len(vals) // 3, len(names), np.int64))
            names.append(name)
        return np.concatenate(tris), np.concatenate(solid), names
    raise SystemExit("%s: neither a binary STL (size 84 + 50 n) nor an ASCII one" % path)


_SECTION = re.compile(r"\((\d+)\s*")
_HEADER = re.compile(r"\(([^()]*)\)")


def read_fluent(path):
    """Nodes, face zones and zone table of an ASCII FLUENT mesh file.

    Returns (nodes (N, 3), zones) where zones maps a face zone id to a dict with name,
    bctype, and the raw body text and facetype of its section (parsed on demand)."""
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rb") as f:
        text = f.read().decode("latin-1")  # a binary file still reads, to be refused below
    node_blocks, face_zones, names = [], {}, {}
    pos = 0
    while True:
        m = _SECTION.search(text, pos)
        if not m:
            break
        index = int(m.group(1))
        pos = m.end()
        if index == 0:  # comment (0 "..."): skip it whole, whatever it holds
            if text.startswith('"', pos):
                end = text.find('"', pos + 1)
                pos = end + 1 if end >= 0 else len(text)
            continue
        if index in (2010, 3010, 2012, 3012, 2013, 3013):
            raise SystemExit("%s: binary FLUENT sections are not read; write the mesh without --binary" % path)
        h = _HEADER.match(text, pos)
        if not h:  # e.g. (2 3): no header list
            continue
        header = h.group(1).split()
        pos = h.end()
        if index == 45:
            # (45 (id bctype name)()) : decimal id
            names[int(header[0])] = (header[1], header[2] if len(header) > 2 else "zone%s" % header[0])
            continue
        if index not in (10, 13) or not header:
            continue
        zone = int(header[0], 16)
        if zone == 0:  # declaration of the totals, no body
            continue
        if text.startswith("(", pos):
            body_end = text.find("))", pos)
            body = text[pos + 1:body_end]
            pos = body_end + 2
        else:
            body = ""
        if index == 10:
            first, last = int(header[1], 16), int(header[2], 16)
            dim = int(header[4]) if len(header) > 4 else 3
            xyz = np.array(body.split(), dtype=np.float64).reshape(-1, dim)
            if len(xyz) != last - first + 1:
                raise SystemExit("%s: node zone %d holds %d nodes, header says %d" % (path, zone, len(xyz), last - first + 1))
            node_blocks.append((first, xyz))
        else:
            face_zones[zone] = {"id": zone, "first": int(header[1], 16), "last": int(header[2], 16),
                                "bc_code": int(header[3], 16), "facetype": int(header[4], 16),
                                "body": body}
    if not node_blocks:
        raise SystemExit("%s: no node section" % path)
    count = max(first + len(xyz) - 1 for first, xyz in node_blocks)
    nodes = np.full((count + 1, 3), np.nan)  # row 0 unused: FLUENT indices are 1-based
    for first, xyz in node_blocks:
        nodes[first:first + len(xyz), :xyz.shape[1]] = xyz
        if xyz.shape[1] == 2:
            nodes[first:first + len(xyz), 2] = 0.0
    for zid, z in face_zones.items():
        bctype, name = names.get(zid, ("wall" if z["bc_code"] == 3 else "code%d" % z["bc_code"], "zone%d" % zid))
        z["bctype"], z["name"] = bctype, name
    return nodes, face_zones


def parse_faces(zone):
    """Faces of a zone section as CSR (offsets, flat 1-based node indices)."""
    counted = zone["facetype"] in (0, 5)
    fixed = {3: 3, 4: 4, 2: 2}.get(zone["facetype"])
    if not counted and fixed is None:
        raise SystemExit("face zone %d: unknown face type %d" % (zone["id"], zone["facetype"]))
    lengths, flat = [], []
    for line in zone["body"].splitlines():
        tok = line.split()
        if not tok:
            continue
        if counted:
            n = int(tok[0], 16)
            if len(tok) != n + 3:
                raise SystemExit("face zone %d: line '%s' does not hold %d nodes and 2 cells" % (zone["id"], line, n))
            nodes = tok[1:1 + n]
        else:
            n = fixed
            nodes = tok[:n]
        lengths.append(n)
        flat.extend(int(t, 16) for t in nodes)
    expected = zone["last"] - zone["first"] + 1
    if len(lengths) != expected:
        raise SystemExit("face zone %d: %d faces read, header says %d" % (zone["id"], len(lengths), expected))
    offsets = np.zeros(len(lengths) + 1, dtype=np.int64)
    np.cumsum(lengths, out=offsets[1:])
    return offsets, np.array(flat, dtype=np.int64)


# ----------------------------------------------------------------------------- geometry

def weld(points, scale):
    """Ids of points equal after rounding to 1e-9 * scale: (unique ids per point, count)."""
    q = np.round(points / (1e-9 * scale)).astype(np.int64)
    _, first, inverse = np.unique(q, axis=0, return_index=True, return_inverse=True)
    return inverse.reshape(-1), first


def fan_triangles(offsets, flat):
    """Fan triangulation about each face's first node: (T, 3) node indices, face of each."""
    n = np.diff(offsets)
    per = np.maximum(n - 2, 0)
    face = np.repeat(np.arange(len(n)), per)
    start = np.repeat(np.cumsum(per) - per, per)
    k = np.arange(per.sum()) - start
    base = offsets[face]
    return np.stack([flat[base], flat[base + k + 1], flat[base + k + 2]], axis=1), face


def unique_edges(offsets, flat):
    """Undirected edges of the faces, each once: (E, 2) node indices."""
    idx = np.arange(len(flat))
    nxt = idx + 1
    nxt[offsets[1:] - 1] = offsets[:-1]
    e = np.sort(np.stack([flat, flat[nxt]], axis=1), axis=1)
    return np.unique(e, axis=0)


def _dot(u, v):
    return np.einsum("ij,ij->i", u, v)


def _cross(u, v):
    return np.stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1],
                     u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                     u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]], axis=1)


def _seg_d2(ap, ab):
    """Squared distance from a + ap to the segment a..a + ab."""
    l2 = _dot(ab, ab)
    t = np.clip(_dot(ap, ab) / np.where(l2 > 0, l2, 1.0), 0.0, 1.0)
    d = ap - t[:, None] * ab
    return _dot(d, d)


def point_triangle_d2(p, a, b, c):
    """Squared distance from points p to triangles (a, b, c), row by row (all (n, 3))."""
    ab, bc, ca = b - a, c - b, a - c
    ap, bp, cp = p - a, p - b, p - c
    n = _cross(ab, -ca)
    nn = _dot(n, n)
    inside = ((_dot(_cross(ab, ap), n) >= 0) & (_dot(_cross(bc, bp), n) >= 0)
              & (_dot(_cross(ca, cp), n) >= 0) & (nn > 0))
    plane = _dot(ap, n) ** 2 / np.where(nn > 0, nn, 1.0)
    edges = np.minimum(np.minimum(_seg_d2(ap, ab), _seg_d2(bp, bc)), _seg_d2(cp, ca))
    return np.where(inside, np.minimum(plane, edges), edges)


def closest_point_on_triangle(p, a, b, c):
    """The nearest point of triangle (a, b, c) to p (single 3-vectors)."""
    n = np.cross(b - a, c - a)
    nn = float(np.dot(n, n))
    if nn > 0:
        q = p - np.dot(p - a, n) / nn * n
        if all(np.dot(np.cross(v1 - v0, q - v0), n) >= 0 for v0, v1 in ((a, b), (b, c), (c, a))):
            return q
    best, bq = math.inf, a
    for v0, v1 in ((a, b), (b, c), (c, a)):
        e = v1 - v0
        l2 = float(np.dot(e, e))
        t = min(max(np.dot(p - v0, e) / l2, 0.0), 1.0) if l2 > 0 else 0.0
        q = v0 + t * e
        d = float(np.dot(p - q, p - q))
        if d < best:
            best, bq = d, q
    return bq


# ----------------------------------------------------------------------------- search

_KEY_OFF = 1 << 20
_KEY_M = 1 << 21


def _keys(ijk):
    i = np.clip(ijk + _KEY_OFF, 0, _KEY_M - 1)
    return i[..., 0] + _KEY_M * (i[..., 1] + _KEY_M * i[..., 2])


class _Level:
    """A sparse uniform grid of cell size h: sorted cell keys, and the triangles of each."""

    def __init__(self, tris, lo, h):
        self.lo, self.h = lo, h
        half_diag2 = (0.5 * math.sqrt(3.0) * h) ** 2 * (1 + 1e-9)
        tmin = np.floor((tris.min(axis=1) - lo) / h).astype(np.int64)
        span = np.floor((tris.max(axis=1) - lo) / h).astype(np.int64) - tmin + 1
        count = span.prod(axis=1)
        keys, ids = [], []
        # triangles in batches of at most ~200k candidate (cell, triangle) pairs
        cum = np.cumsum(count)
        s = 0
        while s < len(tris):
            e = max(int(np.searchsorted(cum, (cum[s - 1] if s else 0) + 200_000, side="right")), s + 1)
            cnt = count[s:e]
            t = np.repeat(np.arange(s, e), cnt)
            local = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            sx, sy = span[t, 0], span[t, 1]
            ijk = tmin[t] + np.stack([local % sx, (local // sx) % sy, local // (sx * sy)], axis=1)
            centre = lo + (ijk + 0.5) * h
            keep = point_triangle_d2(centre, tris[t, 0], tris[t, 1], tris[t, 2]) <= half_diag2
            keys.append(_keys(ijk[keep]))
            ids.append(t[keep])
            s = e
        keys = np.concatenate(keys)
        ids = np.concatenate(ids)
        order = np.argsort(keys, kind="stable")
        keys, self.tri = keys[order], ids[order]
        self.keys, self.start = np.unique(keys, return_index=True)
        self.end = np.append(self.start[1:], len(keys))
        self.entries = len(keys)

    def cell(self, p):
        return np.floor((p - self.lo) / self.h).astype(np.int64)


def _ring_offsets(r):
    g = np.arange(-r, r + 1)
    o = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return o[np.abs(o).max(axis=1) == r]


class TriangleSearch:
    """Exact nearest-triangle queries against a fixed set of triangles."""

    def __init__(self, tris, extra_lo=None, extra_hi=None):
        self.tris = np.ascontiguousarray(tris, dtype=np.float64)
        lo, hi = self.tris.reshape(-1, 3).min(axis=0), self.tris.reshape(-1, 3).max(axis=0)
        if extra_lo is not None:
            lo, hi = np.minimum(lo, extra_lo), np.maximum(hi, extra_hi)
        self.lo, self.hi = lo, hi
        extent = float((hi - lo).max()) or 1.0
        # finest cells: about the typical triangle's size, at least 1/2000 of the extent
        side = (self.tris.max(axis=1) - self.tris.min(axis=1)).max(axis=1)
        h = max(float(np.median(side)), extent / 2000.0, 1e-300)
        self.h0 = h
        self.levels_h = [h]
        while extent / self.levels_h[-1] > 4:
            self.levels_h.append(self.levels_h[-1] * 4)
        self._levels = {}
        self.pairs = 0

    def _level(self, k):
        if k not in self._levels:
            self._levels[k] = _Level(self.tris, self.lo, self.levels_h[k])
        return self._levels[k]

    def _scan(self, lev, p_idx, points, offsets, best, arg):
        """Updates best (squared) / arg for points p_idx with the triangles of the cells at
        the given offsets around each point's cell, skipping cells farther than best."""
        T = self.tris
        for s in range(0, len(p_idx), 5000):
            pi = p_idx[s:s + 5000]
            p = points[pi]
            c = lev.cell(p)
            cells = c[:, None, :] + offsets[None, :, :]
            # squared distance from the point to each cell box, to skip far cells
            lo_box = lev.lo + cells * lev.h
            d = np.maximum(np.maximum(lo_box - p[:, None, :], p[:, None, :] - (lo_box + lev.h)), 0.0)
            near = (d * d).sum(axis=2) < best[pi][:, None]
            k = _keys(cells)
            j = np.searchsorted(lev.keys, k)
            j = np.minimum(j, len(lev.keys) - 1)
            found = (lev.keys[j] == k) & near
            cnt = np.where(found, lev.end[j] - lev.start[j], 0)
            per_point = cnt.sum(axis=1)
            # flatten (point, cell) pairs into (point, triangle) pairs, in point order
            cnt_f, st_f = cnt.reshape(-1), np.where(found, lev.start[j], 0).reshape(-1)
            cum = np.cumsum(per_point)
            # process in batches of points whose pairs fit PAIR_CHUNK
            pb = 0
            while pb < len(pi):
                base = cum[pb - 1] if pb else 0
                pe = int(np.searchsorted(cum, base + PAIR_CHUNK, side="right"))
                pe = max(pe, pb + 1)
                sl = slice(pb * len(offsets), pe * len(offsets))
                cf = cnt_f[sl]
                total = int(cf.sum())
                if total:
                    pos = np.repeat(st_f[sl] - (np.cumsum(cf) - cf), cf) + np.arange(total)
                    tri = lev.tri[pos]
                    owner = np.repeat(np.arange(pb, pe), per_point[pb:pe])
                    d2 = point_triangle_d2(p[owner], T[tri, 0], T[tri, 1], T[tri, 2])
                    self.pairs += total
                    has = per_point[pb:pe] > 0
                    seg = (np.cumsum(per_point[pb:pe]) - per_point[pb:pe])[has]
                    mins = np.minimum.reduceat(d2, seg)
                    first = np.minimum.reduceat(
                        np.where(d2 == np.repeat(mins, per_point[pb:pe][has]), np.arange(total), total), seg)
                    who = pi[pb:pe][has]
                    better = mins < best[who]
                    best[who[better]] = mins[better]
                    arg[who[better]] = tri[first[better]]
                pb = pe

    def query(self, points):
        """(distance, index of the nearest triangle) for each point."""
        points = np.ascontiguousarray(points, dtype=np.float64)
        n = len(points)
        best = np.full(n, np.inf)
        arg = np.full(n, -1, dtype=np.int64)
        active = np.arange(n)
        for k in range(len(self.levels_h)):
            if not len(active):
                break
            lev = self._level(k)
            top = k == len(self.levels_h) - 1
            r = 0
            while len(active) and (r <= 2 or top):
                self._scan(lev, active, points, _ring_offsets(r), best, arg)
                p = points[active]
                rel = (p - lev.lo) / lev.h
                frac = rel - np.floor(rel)
                m = np.minimum(frac, 1 - frac).min(axis=1) * lev.h
                covered = r * lev.h + m
                active = active[~(best[active] <= covered * covered)]
                r += 1
                if top and r * lev.h > 2 * float(np.linalg.norm(self.hi - self.lo)) + 2 * lev.h:
                    # every cell is within the scanned cube: the rest is exact too
                    if len(active) and not np.all(np.isfinite(best[active])):
                        raise RuntimeError("nearest-triangle search found nothing")
                    active = active[:0]
        return np.sqrt(best), arg


# ----------------------------------------------------------------------------- stats

def stats(dist, voxel):
    out = {"points": int(len(dist))}
    if not len(dist):
        return out
    out.update(max=float(dist.max()), p99=float(np.percentile(dist, 99)), mean=float(dist.mean()))
    if voxel:
        out.update(max_voxels=out["max"] / voxel, p99_voxels=out["p99"] / voxel,
                   mean_voxels=out["mean"] / voxel)
        beyond = int((dist > 0.5 * voxel).sum())
        out.update(beyond_half_voxel=beyond, beyond_half_voxel_share=beyond / len(dist),
                   within_half_voxel_share=1 - beyond / len(dist))
    return out


def worst_places(dist, points, labels, nearest, separation):
    """Up to WORST_PLACES worst points, each at least `separation` from the ones before."""
    order = np.argsort(-dist)
    chosen = []
    for i in order[:20000]:
        if len(chosen) >= WORST_PLACES:
            break
        if any(np.linalg.norm(points[i] - points[j]) < separation for j in chosen):
            continue
        chosen.append(i)
    return [dict(distance=float(dist[i]), at=[float(x) for x in points[i]], what=labels(i),
                 nearest=[float(x) for x in nearest(i)]) for i in chosen]


# ----------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("msh", help="FLUENT ASCII mesh (.msh) from mesh2fluent")
    ap.add_argument("stl", help="the surface (.stl, .stl.gz; ASCII or binary)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--vdb", help="distance field: its grid 'surface' gives the voxel size")
    g.add_argument("--voxel", type=float, help="voxel size [world units]")
    ap.add_argument("--zones", help="wall zones to measure, NAME,... (default: every wall zone)")
    ap.add_argument("--feature-angle", type=float, default=30.0, help="degrees (default 30)")
    ap.add_argument("--json", help="write every number to this file")
    args = ap.parse_args(argv)
    t_start = time.time()
    timing = {}

    voxel, voxel_source = None, None
    if args.voxel:
        voxel, voxel_source = args.voxel, "--voxel"
    elif args.vdb:
        import pyopenvdb
        voxel = float(pyopenvdb.read(args.vdb, "surface").transform.voxelSize()[0])
        voxel_source = args.vdb

    # --- mesh
    t = time.time()
    nodes, zones = read_fluent(args.msh)
    walls = [z for z in zones.values() if z["bctype"] == "wall"]
    if args.zones:
        want = [w.strip() for w in args.zones.split(",") if w.strip()]
        by_name = {z["name"].lower(): z for z in zones.values()}
        missing = [w for w in want if w.lower() not in by_name]
        if missing:
            raise SystemExit("no face zone named %s; the file has: %s" % (
                ", ".join(missing), ", ".join("%s (%s)" % (z["name"], z["bctype"]) for z in zones.values())))
        walls = [by_name[w.lower()] for w in want]
    if not walls:
        raise SystemExit("%s: no wall zone; face zones: %s" % (
            args.msh, ", ".join("%s (%s)" % (z["name"], z["bctype"]) for z in zones.values())))
    offs, flats, zone_of_face, zone_info = [np.zeros(1, np.int64)], [], [], []
    nface = 0
    for zi, z in enumerate(walls):
        o, f = parse_faces(z)
        offs.append(o[1:] + (offs[-1][-1] if len(offs) > 1 else 0))
        flats.append(f)
        zone_of_face.append(np.full(len(o) - 1, zi))
        zone_info.append({"name": z["name"], "id": z["id"], "bctype": z["bctype"], "faces": len(o) - 1,
                          "nodes": int(len(np.unique(f)))})
        nface += len(o) - 1
        del z["body"]
    offsets = np.concatenate(offs)
    flat = np.concatenate(flats)
    zone_of_face = np.concatenate(zone_of_face)
    if not len(flat) or np.isnan(nodes[flat]).any():
        raise SystemExit("%s: wall faces are empty or use undefined nodes" % args.msh)
    wall_nodes = np.unique(flat)
    mtri_idx, mtri_face = fan_triangles(offsets, flat)
    mtris = nodes[mtri_idx]
    medges = unique_edges(offsets, flat)
    # area-weighted centroids of the faces (fan triangles)
    area = 0.5 * np.linalg.norm(np.cross(mtris[:, 1] - mtris[:, 0], mtris[:, 2] - mtris[:, 0]), axis=1)
    cen = mtris.mean(axis=1)
    wsum = np.bincount(mtri_face, weights=area, minlength=nface)
    fcen = np.stack([np.bincount(mtri_face, weights=area * cen[:, a], minlength=nface) for a in range(3)], axis=1)
    nverts = np.diff(offsets)
    vmean = np.stack([np.bincount(np.repeat(np.arange(nface), nverts), weights=nodes[flat, a], minlength=nface)
                      for a in range(3)], axis=1) / nverts[:, None]
    ok = wsum > 0
    fcen[ok] /= wsum[ok, None]
    fcen[~ok] = vmean[~ok]
    timing["read_mesh_s"] = time.time() - t

    # --- STL
    t = time.time()
    stris, ssolid, solid_names = read_stl(args.stl)
    if not len(stris):
        raise SystemExit("%s: no triangles" % args.stl)
    allv = stris.reshape(-1, 3)
    diag = float(np.linalg.norm(allv.max(axis=0) - allv.min(axis=0))) or 1.0
    vid, vfirst = weld(allv, diag)
    tv = vid.reshape(-1, 3)
    svert = allv[vfirst]
    scen = stris.mean(axis=1)
    timing["read_stl_s"] = time.time() - t

    # --- feature edges
    t = time.time()
    sn = np.cross(stris[:, 1] - stris[:, 0], stris[:, 2] - stris[:, 0])
    sarea2 = np.linalg.norm(sn, axis=1)
    degenerate = (sarea2 <= 1e-14 * diag * diag) | (tv[:, 0] == tv[:, 1]) | (tv[:, 1] == tv[:, 2]) | (tv[:, 2] == tv[:, 0])
    good = np.nonzero(~degenerate)[0]
    unit = np.zeros_like(sn)
    unit[good] = sn[good] / sarea2[good, None]
    de = np.concatenate([tv[good][:, [0, 1]], tv[good][:, [1, 2]], tv[good][:, [2, 0]]])
    de_tri = np.concatenate([good, good, good])
    und = np.sort(de, axis=1)
    order = np.lexsort((und[:, 1], und[:, 0]))
    und, de, de_tri = und[order], de[order], de_tri[order]
    newgrp = np.ones(len(und), bool)
    newgrp[1:] = np.any(und[1:] != und[:-1], axis=1)
    gstart = np.nonzero(newgrp)[0]
    gsize = np.diff(np.append(gstart, len(und)))
    pair = gstart[gsize == 2]
    t1, t2 = de_tri[pair], de_tri[pair + 1]
    consistent = de[pair, 0] != de[pair + 1, 0]  # (u,v) in one triangle, (v,u) in the other
    cosang = _dot(unit[t1], unit[t2]) * np.where(consistent, 1.0, -1.0)
    angle = np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0)))
    feat = angle > args.feature_angle
    fe = und[pair[feat]]
    fa, fb = svert[fe[:, 0]], svert[fe[:, 1]]
    ts = (np.arange(SAMPLES_PER_EDGE) + 0.5) / SAMPLES_PER_EDGE
    fpts = (fa[:, None, :] + ts[None, :, None] * (fb - fa)[:, None, :]).reshape(-1, 3)
    feature_info = {"feature_angle_deg": args.feature_angle, "feature_edges": int(feat.sum()),
                    "feature_edge_length": float(np.linalg.norm(fb - fa, axis=1).sum()),
                    "manifold_edges": int(len(pair)), "open_edges": int((gsize == 1).sum()),
                    "nonmanifold_edges": int((gsize > 2).sum()),
                    "inconsistently_oriented_edges": int((~consistent).sum()),
                    "degenerate_triangles_skipped": int(degenerate.sum()),
                    "samples_per_edge": SAMPLES_PER_EDGE}
    timing["features_s"] = time.time() - t

    # --- mesh -> STL
    t = time.time()
    p_nodes = nodes[wall_nodes]
    p_mid = 0.5 * (nodes[medges[:, 0]] + nodes[medges[:, 1]])
    m_points = np.concatenate([p_nodes, fcen, p_mid])
    kinds = [("nodes", len(p_nodes)), ("face_centroids", len(fcen)), ("edge_midpoints", len(p_mid))]
    lo = np.minimum(m_points.min(axis=0), allv.min(axis=0))
    hi = np.maximum(m_points.max(axis=0), allv.max(axis=0))
    s_search = TriangleSearch(stris, lo, hi)
    d_m, a_m = s_search.query(m_points)
    timing["mesh_to_stl_s"] = time.time() - t

    # --- STL -> mesh
    t = time.time()
    m_search = TriangleSearch(mtris, lo, hi)
    s_points = np.concatenate([svert, scen, fpts])
    d_s_all, a_s_all = m_search.query(s_points)
    nsv, nsc = len(svert), len(scen)
    d_s, a_s = d_s_all[:nsv + nsc], a_s_all[:nsv + nsc]
    d_f, a_f = d_s_all[nsv + nsc:], a_s_all[nsv + nsc:]
    timing["stl_to_mesh_s"] = time.time() - t

    # --- statistics
    sep = 3 * voxel if voxel else 0.01 * diag
    starts = np.cumsum([0] + [n for _, n in kinds])

    def mesh_label(i):
        k = int(np.searchsorted(starts, i, side="right") - 1)
        j = int(i - starts[k])
        if k == 0:
            node = int(wall_nodes[j])
            face = int(np.nonzero(flat == node)[0][0])
            f = int(np.searchsorted(offsets, face, side="right") - 1)
            return "node %x (zone %s)" % (node, walls[zone_of_face[f]]["name"])
        if k == 1:
            return "centroid of face %d of zone %s" % (j, walls[zone_of_face[j]]["name"])
        return "midpoint of edge %x-%x" % (medges[j, 0], medges[j, 1])

    mesh_to_stl = {"all": stats(d_m, voxel)}
    for (name, _), s, e in zip(kinds, starts[:-1], starts[1:]):
        mesh_to_stl[name] = stats(d_m[s:e], voxel)
    mesh_to_stl["worst"] = worst_places(
        d_m, m_points, mesh_label,
        lambda i: closest_point_on_triangle(m_points[i], *stris[a_m[i]]), sep)

    # per wall zone: its nodes, face centroids and edge midpoints (zones are contiguous)
    ekey = medges[:, 0] * (len(nodes) + 1) + medges[:, 1]
    face_start = np.cumsum([0] + [z["faces"] for z in zone_info])
    for zi, z in enumerate(zone_info):
        f0, f1 = face_start[zi], face_start[zi + 1]
        sub_off = offsets[f0:f1 + 1] - offsets[f0]
        sub_flat = flat[offsets[f0]:offsets[f1]]
        zn = np.searchsorted(wall_nodes, np.unique(sub_flat))
        ze = unique_edges(sub_off, sub_flat)
        zm = np.searchsorted(ekey, ze[:, 0] * (len(nodes) + 1) + ze[:, 1])
        z["mesh_to_stl"] = stats(np.concatenate([d_m[zn], d_m[starts[1] + np.arange(f0, f1)], d_m[starts[2] + zm]]), voxel)

    stl_to_mesh = {"all": stats(d_s, voxel), "vertices": stats(d_s[:nsv], voxel),
                   "triangle_centroids": stats(d_s[nsv:], voxel)}
    solids = []
    for k, name in enumerate(solid_names):
        tk = np.nonzero(ssolid == k)[0]
        vk = np.unique(tv[tk])
        solids.append({"name": name, "triangles": int(len(tk)),
                       "stl_to_mesh": stats(np.concatenate([d_s[vk], d_s[nsv + tk]]), voxel)})
    stl_to_mesh["worst"] = worst_places(
        d_s, s_points[:nsv + nsc],
        lambda i: ("STL vertex %d" % i) if i < nsv else ("centroid of STL triangle %d (solid %s)" % (
            i - nsv, solid_names[ssolid[i - nsv]])),
        lambda i: closest_point_on_triangle(s_points[i], *mtris[a_s[i]]), sep)

    edges = dict(feature_info)
    edges.update(stats(d_f, voxel))
    if voxel and len(d_f):
        per_edge = d_f.reshape(-1, SAMPLES_PER_EDGE).max(axis=1)
        edges["edges_entirely_within_half_voxel_share"] = float((per_edge <= 0.5 * voxel).mean())
    edges["worst"] = worst_places(
        d_f, fpts, lambda i: "feature edge %d (STL vertices %d-%d), sample %d" % (
            i // SAMPLES_PER_EDGE, fe[i // SAMPLES_PER_EDGE, 0], fe[i // SAMPLES_PER_EDGE, 1], i % SAMPLES_PER_EDGE),
        lambda i: closest_point_on_triangle(fpts[i], *mtris[a_f[i]]), sep)
    timing["total_s"] = time.time() - t_start

    result = {
        "mesh": os.path.abspath(args.msh), "stl": os.path.abspath(args.stl),
        "voxel": voxel, "voxel_source": voxel_source,
        "wall_zones": zone_info,
        "other_face_zones": [{"name": z["name"], "bctype": z["bctype"], "faces": z["last"] - z["first"] + 1}
                             for z in zones.values() if z not in walls],
        "mesh_wall": {"faces": int(nface), "nodes": int(len(wall_nodes)), "edges": int(len(medges)),
                      "triangles": int(len(mtris)), "area": float(area.sum())},
        "stl_solids": solids,
        "stl_surface": {"triangles": int(len(stris)), "vertices": int(nsv),
                        "area": float(0.5 * sarea2.sum()), "bbox_diagonal": diag},
        "mesh_to_stl": mesh_to_stl, "stl_to_mesh": stl_to_mesh, "feature_edges": edges,
        "search": {"stl_cell": s_search.h0, "mesh_cell": m_search.h0,
                   "pairs_evaluated": int(s_search.pairs + m_search.pairs)},
        "timing": timing,
    }
    print_table(result, args)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
    return result


def print_table(r, args):
    v = r["voxel"]
    print("wall_deviation: %s vs %s" % (args.msh, args.stl))
    print("voxel: %s" % ("%.6g (%s)" % (v, r["voxel_source"]) if v else "not given (no voxel columns)"))
    print("walls: " + ", ".join("%s (%s, %d faces)" % (z["name"], z["bctype"], z["faces"]) for z in r["wall_zones"])
          + "; area %.6g vs STL %.6g" % (r["mesh_wall"]["area"], r["stl_surface"]["area"]))
    fe = r["feature_edges"]
    print("STL: %d triangles, %d vertices; %d feature edges > %g deg (%d open, %d non-manifold, %d flipped)"
          % (r["stl_surface"]["triangles"], r["stl_surface"]["vertices"], fe["feature_edges"],
             fe["feature_angle_deg"], fe["open_edges"], fe["nonmanifold_edges"], fe["inconsistently_oriented_edges"]))
    print()
    head = "%-28s %9s %11s %11s %11s" % ("", "points", "max", "p99", "mean")
    if v:
        head += " %7s %7s %7s %9s" % ("max/vx", "p99/vx", "mean/vx", ">0.5vx")
    print(head)

    def row(label, s):
        if not s.get("points"):
            print("%-28s %9d" % (label, 0))
            return
        line = "%-28s %9d %11.4g %11.4g %11.4g" % (label, s["points"], s["max"], s["p99"], s["mean"])
        if v:
            line += " %7.3f %7.3f %7.3f %8.2f%%" % (s["max_voxels"], s["p99_voxels"], s["mean_voxels"],
                                                    100 * s["beyond_half_voxel_share"])
        print(line)

    m = r["mesh_to_stl"]
    row("mesh->STL  nodes", m["nodes"])
    row("           face centroids", m["face_centroids"])
    row("           edge midpoints", m["edge_midpoints"])
    row("           all", m["all"])
    s = r["stl_to_mesh"]
    row("STL->mesh  vertices", s["vertices"])
    row("           tri centroids", s["triangle_centroids"])
    row("           all", s["all"])
    row("feature edges (%d/edge)" % fe["samples_per_edge"], fe)
    if v and fe.get("points"):
        print("feature edges: %.1f%% of samples within 0.5 voxel; %.1f%% of edges entirely within"
              % (100 * fe["within_half_voxel_share"], 100 * fe["edges_entirely_within_half_voxel_share"]))
    if len(r["wall_zones"]) > 1 or len(r["stl_solids"]) > 1:
        print()
        for z in r["wall_zones"]:
            row("mesh->STL  zone %s" % z["name"], z["mesh_to_stl"])
        for z in r["stl_solids"]:
            row("STL->mesh  solid %s" % z["name"], z["stl_to_mesh"])
    print()
    for title, key in (("mesh->STL", m), ("STL->mesh", s), ("feature edges", fe)):
        for k, w in enumerate(key["worst"][:3]):
            vx = " (%.2f vx)" % (w["distance"] / v) if v else ""
            print("%-14s %s %.4g%s at (%.5g, %.5g, %.5g): %s" % (
                title if k == 0 else "", "worst" if k == 0 else "next ", w["distance"], vx, *w["at"], w["what"]))
    t = r["timing"]
    print()
    print("time: %.2f s (read mesh %.2f, STL %.2f, mesh->STL %.2f, STL->mesh + edges %.2f); %d point-triangle pairs"
          % (t["total_s"], t["read_mesh_s"], t["read_stl_s"], t["mesh_to_stl_s"], t["stl_to_mesh_s"],
             r["search"]["pairs_evaluated"]))


if __name__ == "__main__":
    main()
