// Ray casting for the virtual rig (internal): double-precision vector maths,
// analytic primitives and a BVH over the triangles of meshes and height
// fields. Built once per scene; queried only while the static per-pixel cache
// is made, never per capture.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "sltune/devices/sim/virtual_rig.h"

namespace sltune::devices::sim::internal {

struct V3 {
  double x = 0, y = 0, z = 0;
  V3() = default;
  V3(double a, double b, double c) : x(a), y(b), z(c) {}
  explicit V3(const Vec3& v) : x(v[0]), y(v[1]), z(v[2]) {}
  double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};
inline V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator-(V3 a) { return {-a.x, -a.y, -a.z}; }
inline V3 operator*(V3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline V3 operator*(double s, V3 a) { return a * s; }
inline double Dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 Cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline double Norm(V3 a) { return std::sqrt(Dot(a, a)); }
inline V3 Normalized(V3 a) {
  const double n = Norm(a);
  return n > 0 ? a * (1.0 / n) : a;
}
inline V3 Min(V3 a, V3 b) { return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)}; }
inline V3 Max(V3 a, V3 b) { return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)}; }

// Row-major 3 x 3 rotation.
struct M3 {
  std::array<double, 9> m{1, 0, 0, 0, 1, 0, 0, 0, 1};
  V3 operator*(V3 v) const {
    return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
            m[6] * v.x + m[7] * v.y + m[8] * v.z};
  }
  // R^T v.
  V3 TransposeTimes(V3 v) const {
    return {m[0] * v.x + m[3] * v.y + m[6] * v.z, m[1] * v.x + m[4] * v.y + m[7] * v.z,
            m[2] * v.x + m[5] * v.y + m[8] * v.z};
  }
  V3 Column(int j) const { return {m[j], m[3 + j], m[6 + j]}; }
};
// R = Rz(rz) * Ry(ry) * Rx(rx), angles in degrees.
M3 RotationFromDegrees(const Vec3& deg);

// A rigid pose: world = R * local + t.
struct Pose {
  M3 r;
  V3 t;
  V3 ToWorld(V3 local) const { return r * local + t; }
  V3 ToLocal(V3 world) const { return r.TransposeTimes(world - t); }
};

struct Ray {
  V3 origin, dir;  // dir need not be unit length; t is in units of |dir|
};

struct Hit {
  double t = std::numeric_limits<double>::infinity();
  V3 normal;       // geometric normal, unit, world frame (either side)
  int object = -1; // index into Scene::objects
};

struct Triangle {
  V3 v0, e1, e2;   // v1 = v0 + e1, v2 = v0 + e2 (world frame)
  int object = 0;
};

// Bounding volume hierarchy over triangles (binned SAH build).
class TriangleBvh {
 public:
  void Build(std::vector<Triangle> triangles);
  bool empty() const { return tris_.empty(); }
  std::size_t size() const { return tris_.size(); }
  // Closest hit with t in (t_min, hit->t); updates *hit.
  bool Intersect(const Ray& ray, double t_min, Hit* hit) const;
  // Any hit with t in (t_min, t_max).
  bool Occluded(const Ray& ray, double t_min, double t_max) const;

 private:
  struct Node {
    V3 lo, hi;
    int first = 0;   // leaf: first triangle; inner: right child (left = this + 1)
    int count = 0;   // 0 for inner nodes
  };
  int BuildNode(int begin, int end, int depth);
  std::vector<Triangle> tris_;
  std::vector<Node> nodes_;
};

// The analytic primitives (plane, box, sphere, cylinder) in their local frame.
struct Primitive {
  Object::Kind kind = Object::Kind::kPlane;
  int object = 0;
  Pose pose;
  V3 half;         // plane: half width/height (0 = infinite); box: half extents
  double radius = 0, half_length = 0;
  bool Intersect(const Ray& world_ray, double t_min, Hit* hit) const;
};

// Everything a ray can hit. Meshes are loaded and height fields tessellated
// by BuildWorld (mesh.cc / world.cc).
class World {
 public:
  std::vector<Primitive> primitives;
  std::vector<Pose> object_poses;  // per Scene::objects entry: local <-> world (textures)
  TriangleBvh bvh;

  bool Intersect(const Ray& ray, double t_min, Hit* hit) const;
  bool Occluded(const Ray& ray, double t_min, double t_max) const;
};

// Loads a mesh with assimp into world-frame triangles (object `index`).
// With `folders` (a scene a client named) the mesh must lie inside one of
// them and is read beneath its descriptor, at most kMaxMeshFileBytes, then
// given to assimp as bytes; without, assimp opens the path. Errors name the
// object and the path.
core::Status LoadMeshTriangles(const Object& object, int index, const std::string& base_dir,
                               const ServedFolders* folders, std::vector<Triangle>* out);

// Builds the world of a checked scene.
core::StatusOr<World> BuildWorld(const Scene& scene);

}  // namespace sltune::devices::sim::internal
