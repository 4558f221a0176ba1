#!/usr/bin/python3
"""Peer comparison: Open3D global registration on fracrecon's own inputs.

For one phantom case and the fracrecon result directory made from it, puts every
non-base fragment onto the template with two general-purpose pipelines of
Open3D (Debian python3-open3d):

  ransac: FPFH features + RANSAC feature-matching global registration,
          refined by point-to-plane ICP;
  fgr:    FPFH features + Fast Global Registration, refined by the same ICP.

Inputs are exactly what fracrecon matched: the fragment's outer surface
(RESULT/classes/<id>.ply faces whose "class" is not 1 = fracture) in its
fractured position, and RESULT/template.stl (the mirrored intact tibia that
fracrecon registered into the fractured frame). Parameters follow Open3D's
global-registration tutorial, scaled to the voxel size (default: the largest
spacing of the fractured CT): downsampling voxel v, normals radius 2v,
FPFH radius 5v, RANSAC distance 1.5v, FGR distance 0.5v, ICP distance 0.4v
(v for the ICP when the coarse pose is farther).

Each predicted pose is scored like `fracrecon evaluate` scores fracrecon's:
TRE = mean over the true surface's unique vertices v of |T_pred v - T_true v|,
where the result fragment is matched to its true fragment through the
evaluation JSON (predicted_id per truth fragment).

Usage:
  peer_open3d.py --case CASE --result RESULT --evaluation EVAL.json --out PEER.json
                 [--voxel MM] [--methods ransac,fgr] [--seed N] [--threads N]
Exit status: 0 done, 2 usage/input error, 3 Open3D not installed.
Runs with Debian's /usr/bin/python3 (where apt puts open3d) and numpy.
"""

import argparse
import json
import os
import struct
import sys
import time

ABSENT_EXIT = 3


def _import_open3d():
    try:
        import numpy  # noqa: F401
        import open3d  # noqa: F401
    except ImportError as e:
        sys.stderr.write(
            "peer_open3d: Open3D is not available to %s (%s).\n"
            "  Install it with: apt-get install -y python3-open3d   (Debian 12), and run this\n"
            "  script with /usr/bin/python3. The peer comparison is skipped.\n" % (sys.executable, e))
        sys.exit(ABSENT_EXIT)


# ---------------------------------------------------------------- mesh files

def read_stl(path):
    """Binary or ASCII STL -> (unique vertices #V x 3, faces #F x 3), as numpy arrays."""
    import numpy as np
    with open(path, "rb") as f:
        data = f.read()
    tri = None
    if len(data) >= 84:
        (n,) = struct.unpack_from("<I", data, 80)
        if 84 + 50 * n == len(data):
            rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                                count=n, offset=84)
            tri = rec["v"].astype(np.float64).reshape(-1, 3)
    if tri is None:  # ASCII
        pts = [list(map(float, line.split()[1:4])) for line in data.decode("ascii", "replace").splitlines()
               if line.strip().startswith("vertex")]
        tri = np.array(pts, dtype=np.float64).reshape(-1, 3)
    verts, inverse = np.unique(tri, axis=0, return_inverse=True)
    return verts, inverse.reshape(-1, 3)


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_ply(path):
    """PLY (ascii or binary_little_endian) -> (vertices #V x 3, faces #F x 3, {face property: array})."""
    import numpy as np
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header")
    end = data.index(b"\n", end) + 1
    header = data[:end].decode("ascii").splitlines()
    fmt, elements = None, []
    for line in header:
        t = line.split()
        if not t:
            continue
        if t[0] == "format":
            fmt = t[1]
        elif t[0] == "element":
            elements.append({"name": t[1], "count": int(t[2]), "props": []})
        elif t[0] == "property":
            if t[1] == "list":
                elements[-1]["props"].append((t[4], "list", _PLY_TYPES[t[2]], _PLY_TYPES[t[3]]))
            else:
                elements[-1]["props"].append((t[2], _PLY_TYPES[t[1]]))
    if fmt not in ("ascii", "binary_little_endian"):
        raise ValueError("%s: PLY format %s not supported" % (path, fmt))
    out = {}
    if fmt == "ascii":
        tokens = data[end:].split()
        pos = 0
        for e in elements:
            rows = []
            for _ in range(e["count"]):
                row = {}
                for p in e["props"]:
                    if p[1] == "list":
                        k = int(tokens[pos]); pos += 1
                        row[p[0]] = [float(x) for x in tokens[pos:pos + k]]; pos += k
                    else:
                        row[p[0]] = float(tokens[pos]); pos += 1
                rows.append(row)
            out[e["name"]] = {p[0]: np.array([r[p[0]] for r in rows]) for p in e["props"]}
    else:
        pos = end
        for e in elements:
            props = e["props"]
            has_list = any(p[1] == "list" for p in props)
            if not has_list:
                dt = np.dtype([(p[0], "<" + p[1]) for p in props])
                arr = np.frombuffer(data, dtype=dt, count=e["count"], offset=pos)
                pos += dt.itemsize * e["count"]
                out[e["name"]] = {p[0]: arr[p[0]] for p in props}
                continue
            # Lists: fast path when every list has the same length (triangles).
            first = pos
            fixed = []
            for p in props:
                if p[1] == "list":
                    cnt = np.frombuffer(data, dtype="<" + p[2], count=1, offset=first)[0]
                    fixed.append((p[0] + "__n", "<" + p[2]))
                    fixed.append((p[0], "<" + p[3], (int(cnt),)))
                    first += np.dtype("<" + p[2]).itemsize + int(cnt) * np.dtype("<" + p[3]).itemsize
                else:
                    fixed.append((p[0], "<" + p[1]))
                    first += np.dtype("<" + p[1]).itemsize
            dt = np.dtype(fixed)
            arr = np.frombuffer(data, dtype=dt, count=e["count"], offset=pos)
            for p in props:
                if p[1] == "list" and not np.all(arr[p[0] + "__n"] == arr[p[0]].shape[1]):
                    raise ValueError("%s: PLY lists of varying length not supported" % path)
            pos += dt.itemsize * e["count"]
            out[e["name"]] = {p[0]: arr[p[0]] for p in props}
    v = out["vertex"]
    verts = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
    face = out.get("face", {})
    key = "vertex_indices" if "vertex_indices" in face else ("vertex_index" if "vertex_index" in face else None)
    faces = np.asarray(face[key], dtype=np.int64).reshape(-1, 3) if key else np.zeros((0, 3), np.int64)
    extra = {k: np.asarray(a) for k, a in face.items() if k not in ("vertex_indices", "vertex_index")}
    return verts, faces, extra


# ---------------------------------------------------------------- geometry

def apply(T, pts):
    return pts @ T[:3, :3].T + T[:3, 3]


def tre(T_pred, T_true, verts):
    import numpy as np
    return float(np.mean(np.linalg.norm(apply(T_pred, verts) - apply(T_true, verts), axis=1)))


def rotation_error_deg(T_pred, T_true):
    import numpy as np
    R = T_pred[:3, :3] @ T_true[:3, :3].T
    c = max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0))
    return float(np.degrees(np.arccos(c)))


def outer_point_cloud(o3d, verts, faces, classes):
    """The vertices of the outer faces (class != 1) as a point cloud."""
    import numpy as np
    keep = classes != 1
    f = faces[keep]
    if len(f) == 0:
        return None, 0
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(verts), o3d.utility.Vector3iVector(f.astype(np.int32)))
    mesh.remove_unreferenced_vertices()
    # The mesh's own vertices are the cloud (what fracrecon samples from); the
    # voxel downsampling below evens their density.
    pcd = o3d.geometry.PointCloud(mesh.vertices)
    return pcd, int(len(f))


def preprocess(o3d, pcd, voxel):
    down = pcd.voxel_down_sample(voxel)
    down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.0 * voxel, max_nn=30))
    fpfh = o3d.pipelines.registration.compute_fpfh_feature(
        down, o3d.geometry.KDTreeSearchParamHybrid(radius=5.0 * voxel, max_nn=100))
    return down, fpfh


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", required=True)
    ap.add_argument("--result", required=True)
    ap.add_argument("--evaluation", required=True, help="the JSON line of `fracrecon evaluate`, in a file")
    ap.add_argument("--out", required=True)
    ap.add_argument("--voxel", type=float, default=0.0, help="mm; default: largest fractured CT spacing")
    ap.add_argument("--methods", default="ransac,fgr")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=0, help="OpenMP threads (0: leave as is)")
    ap.add_argument("--ransac-iterations", type=int, default=100000)
    ap.add_argument("--ransac-confidence", type=float, default=0.999)
    args = ap.parse_args()

    if args.threads > 0:
        os.environ["OMP_NUM_THREADS"] = str(args.threads)
    _import_open3d()
    import numpy as np
    import open3d as o3d
    reg = o3d.pipelines.registration
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    o3d.utility.random.seed(args.seed)

    try:
        with open(os.path.join(args.case, "truth.json")) as f:
            truth = json.load(f)
        with open(os.path.join(args.result, "result.json")) as f:
            result = json.load(f)
        with open(args.evaluation) as f:
            evaluation = json.load(f)
    except (OSError, ValueError) as e:
        sys.stderr.write("peer_open3d: %s\n" % e)
        return 2

    voxel = args.voxel
    if voxel <= 0:
        voxel = max(truth["fractured"]["spacing_mm"])
    methods = [m for m in args.methods.split(",") if m]
    for m in methods:
        if m not in ("ransac", "fgr"):
            sys.stderr.write("peer_open3d: unknown method %s\n" % m)
            return 2

    truth_by_id = {f["id"]: f for f in truth["fragments"]}
    pred_to_truth = {}
    for fe in evaluation.get("fragments", []):
        if fe.get("predicted_id"):
            pred_to_truth[fe["predicted_id"]] = fe["truth_id"]

    # Target: the template fracrecon used.
    t0 = time.perf_counter()
    tv, tf = read_stl(os.path.join(args.result, "template.stl"))
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(tv))
    target_down, target_fpfh = preprocess(o3d, target, voxel)
    template_prep_s = time.perf_counter() - t0

    records = []
    base_id = result.get("base_fragment", "F1")
    for frag in result["fragments"]:
        pid = frag["id"]
        if pid == base_id or frag.get("bone", "tibia") != "tibia":
            continue
        tid = pred_to_truth.get(pid)
        rec = {"predicted_id": pid, "truth_id": tid, "fracrecon_status": frag.get("status")}
        ply = os.path.join(args.result, "classes", pid + ".ply")
        try:
            verts, faces, extra = read_ply(ply)
        except (OSError, ValueError, KeyError) as e:
            rec["error"] = "cannot read %s: %s" % (ply, e)
            records.append(rec)
            continue
        classes = extra.get("class", np.zeros(len(faces), dtype=np.int32))
        t1 = time.perf_counter()
        src, outer_faces = outer_point_cloud(o3d, verts, faces, classes)
        if src is None:
            rec["error"] = "no outer faces"
            records.append(rec)
            continue
        src_down, src_fpfh = preprocess(o3d, src, voxel)
        prep_s = time.perf_counter() - t1
        rec.update({"outer_faces": outer_faces, "source_points": len(src_down.points), "prep_s": prep_s})
        T_true = None
        tverts = None
        if tid is not None and tid in truth_by_id:
            T_true = np.array(truth_by_id[tid]["transform"], dtype=np.float64)
            surf = truth_by_id[tid].get("surface", "truth/fragments/%s.stl" % tid)
            tverts, _ = read_stl(os.path.join(args.case, surf))
        target_icp = target_down  # has normals (point-to-plane needs the target's only)
        for m in methods:
            t2 = time.perf_counter()
            if m == "ransac":
                coarse = reg.registration_ransac_based_on_feature_matching(
                    src_down, target_down, src_fpfh, target_fpfh, True, 1.5 * voxel,
                    reg.TransformationEstimationPointToPoint(False), 3,
                    [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                     reg.CorrespondenceCheckerBasedOnDistance(1.5 * voxel)],
                    reg.RANSACConvergenceCriteria(args.ransac_iterations, args.ransac_confidence))
            else:
                coarse = reg.registration_fgr_based_on_feature_matching(
                    src_down, target_down, src_fpfh, target_fpfh,
                    reg.FastGlobalRegistrationOption(maximum_correspondence_distance=0.5 * voxel))
            t3 = time.perf_counter()
            fine = reg.registration_icp(src_down, target_icp, 0.4 * voxel, coarse.transformation,
                                        reg.TransformationEstimationPointToPlane(),
                                        reg.ICPConvergenceCriteria(max_iteration=50))
            t4 = time.perf_counter()
            T = np.asarray(fine.transformation)
            r = {"coarse_s": t3 - t2, "icp_s": t4 - t3, "seconds": prep_s + (t4 - t2),
                 "fitness": float(fine.fitness), "inlier_rmse_mm": float(fine.inlier_rmse),
                 "transform": T.tolist()}
            if T_true is not None:
                r["tre_mm"] = tre(T, T_true, tverts)
                r["rotation_error_deg"] = rotation_error_deg(T, T_true)
            rec[m] = r
        records.append(rec)

    out = {"schema": "fracrecon.peer_open3d/v1", "open3d_version": o3d.__version__, "case": args.case,
           "result": args.result, "voxel_mm": voxel, "methods": methods, "template_points": int(len(tv)),
           "template_down_points": len(target_down.points), "template_prep_s": template_prep_s,
           "parameters": {"normal_radius_mm": 2 * voxel, "fpfh_radius_mm": 5 * voxel,
                          "ransac_distance_mm": 1.5 * voxel, "ransac_iterations": args.ransac_iterations,
                          "ransac_confidence": args.ransac_confidence, "fgr_distance_mm": 0.5 * voxel,
                          "icp_distance_mm": 0.4 * voxel},
           "fragments": records}
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    for rec in records:
        parts = ["%-4s->%-4s" % (rec["predicted_id"], rec.get("truth_id") or "-")]
        for m in methods:
            r = rec.get(m)
            if r:
                parts.append("%s TRE %s mm %.2f s" % (m, "%.2f" % r["tre_mm"] if "tre_mm" in r else "-", r["seconds"]))
        if "error" in rec:
            parts.append(rec["error"])
        print("peer_open3d: " + "  ".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
