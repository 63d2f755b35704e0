#!/usr/bin/python3
"""Reads a `sltune scan` directory back with Open3D (a real consumer) and checks
it against depth.npy: the point count and every coordinate. Exit 0 = all good,
1 = a check failed (the reason on stderr), 77 = python3-open3d is missing.
Usage: read_scan_open3d.py DIR"""
import json
import sys

try:
    import numpy as np
    import open3d as o3d
except ImportError as error:
    print(f"python3-open3d is not installed ({error}): apt-get install python3-open3d", file=sys.stderr)
    sys.exit(77)


def fail(message):
    print(message, file=sys.stderr)
    sys.exit(1)


scan = sys.argv[1]
depth = np.load(f"{scan}/depth.npy")
has_depth = np.isfinite(depth)
height, width = depth.shape

# cloud.ply: as many points as depth values, with the depth's z, in pixel order.
cloud = o3d.io.read_point_cloud(f"{scan}/cloud.ply")
points = np.asarray(cloud.points)
if len(points) != int(has_depth.sum()):
    fail(f"cloud.ply has {len(points)} points, depth.npy {int(has_depth.sum())} values")
if len(points) == 0:
    fail("the scan has no points")
if not np.allclose(points[:, 2], depth[has_depth], rtol=0, atol=1e-6):
    fail("cloud.ply's z differ from depth.npy's (in row-major pixel order)")
if not cloud.has_colors() or np.asarray(cloud.colors).shape != points.shape:
    fail("cloud.ply has no colours")
# Its normals: unit (or 0 0 0 where the neighbours do not tell), facing the camera.
if not cloud.has_normals():
    fail("cloud.ply has no normals")
normals = np.asarray(cloud.normals)
lengths = np.linalg.norm(normals, axis=1)
known = lengths > 0
if not np.allclose(lengths[known], 1, atol=1e-5):
    fail("cloud.ply's normals are not unit length")
if known.mean() < 0.9:
    fail(f"only {known.mean():.1%} of the points have a normal")
if (np.einsum("ij,ij->i", normals[known], points[known]) >= 0).any():
    fail("a normal in cloud.ply faces away from the camera")

# intrinsics.json: what Open3D itself would write for the same camera.
intrinsic = o3d.io.read_pinhole_camera_intrinsic(f"{scan}/intrinsics.json")
if (intrinsic.width, intrinsic.height) != (width, height):
    fail(f"intrinsics.json says {intrinsic.width} x {intrinsic.height}, the depth is {width} x {height}")
fx, fy = intrinsic.get_focal_length()
cx, cy = intrinsic.get_principal_point()
ours = json.load(open(f"{scan}/intrinsics.json"))
o3d.io.write_pinhole_camera_intrinsic(f"{scan}/open3d_intrinsics.json", intrinsic)
theirs = json.load(open(f"{scan}/open3d_intrinsics.json"))
if theirs["intrinsic_matrix"] != ours["intrinsic_matrix"]:
    fail(f"Open3D writes the matrix as {theirs['intrinsic_matrix']}, intrinsics.json has {ours['intrinsic_matrix']}")

# depth.png + intrinsics.json: Open3D's own back-projection (a pinhole, no
# distortion) agrees with the cloud within the PNG's millimetre rounding and
# the lens's distortion (a few tenths of a pixel on the virtual rig).
image = o3d.io.read_image(f"{scan}/depth.png")
millimetres = np.asarray(image)
if millimetres.dtype != np.uint16:
    fail(f"depth.png reads as {millimetres.dtype}, not 16-bit")
if not np.array_equal(millimetres > 0, has_depth):
    fail("depth.png's non-zero pixels differ from depth.npy's finite ones")
if np.abs(millimetres[has_depth] - 1000.0 * depth[has_depth]).max() > 0.5 + 1e-3:
    fail("depth.png is not depth.npy in rounded millimetres")
back = np.asarray(o3d.geometry.PointCloud.create_from_depth_image(
    image, intrinsic, depth_scale=1000.0, depth_trunc=1000.0, stride=1).points)
if len(back) != len(points):
    fail(f"Open3D back-projects {len(back)} points from depth.png, cloud.ply has {len(points)}")
gap = np.abs(back - points)
# z: the PNG's rounding; x, y: rounding and distortion (pinhole back-projection).
if gap[:, 2].max() > 0.5e-3 + 1e-6:
    fail(f"z differs by up to {gap[:, 2].max() * 1000:.3f} mm")
lateral = np.percentile(gap[:, :2], 99)
if lateral > 2e-3:
    fail(f"x, y differ by {lateral * 1000:.3f} mm at the 99th percentile")
print(json.dumps({"points": len(points), "width": width, "height": height, "fx": fx, "fy": fy, "cx": cx, "cy": cy,
                  "max_z_gap_mm": float(gap[:, 2].max() * 1000), "p99_xy_gap_mm": float(lateral * 1000)}))
