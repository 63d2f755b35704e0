// Scene -> World: poses, analytic primitives, tessellated height fields and
// meshes (through assimp) in one BVH.
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#include <cctype>
#include <filesystem>
#include <system_error>

#include "geometry.h"
#include "noise.h"
#include "sltune/core/shown.h"

namespace sltune::devices::sim::internal {

namespace {

std::string ObjectLabel(const Object& o, int index) {
  std::string s = "objects[" + std::to_string(index) + "]";
  if (!o.name.empty()) s += " ('" + o.name + "')";
  return s;
}

Pose PoseOf(const Object& o) { return {RotationFromDegrees(o.rotation_deg), V3(o.center)}; }

void TessellateHeightField(const Object& o, int index, std::uint64_t seed, std::vector<Triangle>* out) {
  const Pose pose = PoseOf(o);
  const int nx = o.resolution[0], ny = o.resolution[1];
  const double w = o.size[0], h = o.size[1];
  std::vector<V3> verts(static_cast<std::size_t>(nx + 1) * (ny + 1));
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      const double x = -0.5 * w + w * i / nx, y = -0.5 * h + h * j / ny;
      const double z = -o.amplitude * ValueNoise3(x / o.wavelength, y / o.wavelength, 0.5, seed);
      verts[static_cast<std::size_t>(j) * (nx + 1) + i] = pose.ToWorld({x, y, z});
    }
  auto at = [&](int i, int j) { return verts[static_cast<std::size_t>(j) * (nx + 1) + i]; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const V3 a = at(i, j), b = at(i + 1, j), c = at(i, j + 1), d = at(i + 1, j + 1);
      out->push_back({a, b - a, d - a, index});
      out->push_back({a, d - a, c - a, index});
    }
}

// Opens no file: a mesh given as bytes (ReadFileFromMemory) gets no side
// files (an OBJ's .mtl, a glTF's .bin) by name from outside the checked folders.
class NoFilesIOSystem final : public Assimp::IOSystem {
 public:
  bool Exists(const char*) const override { return false; }
  char getOsSeparator() const override { return '/'; }
  Assimp::IOStream* Open(const char*, const char*) override { return nullptr; }
  void Close(Assimp::IOStream* stream) override { delete stream; }
};

// The bytes of a mesh of a scene a client named, read beneath `folders`.
core::StatusOr<std::string> ReadCheckedMesh(const std::string& label,
                                            const std::filesystem::path& path,
                                            const ServedFolders& folders) {
  CheckedFile file = folders.ReadFile(path, kMaxMeshFileBytes);
  const std::string shown = core::Shown(path.string());
  switch (file.result) {
    case CheckedResult::kOk:
      return std::move(file.bytes);
    case CheckedResult::kOutside:
      return core::InvalidArgument(
          label + ".path: mesh " + shown +
          ": a scene a client names may use meshes only inside the daemon's scene_dirs");
    case CheckedResult::kTooLarge:
      return core::InvalidArgument(label + ".path: mesh " + shown + " holds more than " +
                                   std::to_string(kMaxMeshFileBytes >> 20) + " MiB");
    case CheckedResult::kMissing:
    case CheckedResult::kWrongKind:
      break;
  }
  return core::NotFound(label + ".path: mesh file " + shown + " does not exist or is not a file");
}

}  // namespace

core::Status LoadMeshTriangles(const Object& object, int index, const std::string& base_dir,
                               const ServedFolders* folders, std::vector<Triangle>* out) {
  namespace fs = std::filesystem;
  const std::string label = ObjectLabel(object, index);
  fs::path path(object.path);
  if (path.is_relative() && !base_dir.empty()) path = fs::path(base_dir) / path;
  std::string bytes;
  if (folders) {
    auto read = ReadCheckedMesh(label, path, *folders);
    if (!read.ok()) return read.status();
    bytes = std::move(*read);
  } else {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec))
      return core::NotFound(label + ".path: mesh file '" + path.string() +
                            "' does not exist or is not a file");
  }
  try {
    Assimp::Importer importer;
    importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
    const unsigned flags = aiProcess_Triangulate | aiProcess_PreTransformVertices |
                           aiProcess_SortByPType | aiProcess_JoinIdenticalVertices;
    const aiScene* scene = nullptr;
    if (folders) {
      // The extension picks the importer, as it does for a file.
      std::string hint = path.extension().string();
      if (!hint.empty()) hint.erase(0, 1);
      std::transform(hint.begin(), hint.end(), hint.begin(),
                     [](unsigned char c) { return std::tolower(c); });
      if (hint.size() > 16) hint.clear();
      importer.SetIOHandler(new NoFilesIOSystem);
      scene = importer.ReadFileFromMemory(bytes.data(), bytes.size(), flags, hint.c_str());
    } else {
      scene = importer.ReadFile(path.string(), flags);
    }
    if (scene == nullptr)
      return core::InvalidArgument(label + ".path: assimp cannot load mesh '" + path.string() +
                                   "': " + importer.GetErrorString());
    std::vector<V3> tri_verts;
    V3 lo(1e300, 1e300, 1e300), hi(-1e300, -1e300, -1e300);
    for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
      const aiMesh* mesh = scene->mMeshes[m];
      for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
        const aiFace& face = mesh->mFaces[f];
        if (face.mNumIndices != 3) continue;
        for (int k = 0; k < 3; ++k) {
          if (face.mIndices[k] >= mesh->mNumVertices) continue;
          const aiVector3D& v = mesh->mVertices[face.mIndices[k]];
          const V3 p(v.x, v.y, v.z);
          if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
            return core::InvalidArgument(label + ".path: mesh '" + path.string() + "' has a non-finite vertex");
          tri_verts.push_back(p);
          lo = Min(lo, p);
          hi = Max(hi, p);
        }
      }
    }
    if (tri_verts.empty())
      return core::InvalidArgument(label + ".path: mesh '" + path.string() +
                                   "' has no triangles (a point cloud or line set cannot be rendered)");
    const V3 ext = hi - lo;
    const double largest = std::max({ext.x, ext.y, ext.z});
    double scale = object.scale;
    if (object.fit_size > 0.0) {
      if (!(largest > 0.0))
        return core::InvalidArgument(label + ".fit_size: mesh '" + path.string() + "' has zero extent");
      scale = object.fit_size / largest;
    }
    const V3 centre = (lo + hi) * 0.5;
    const Pose pose = PoseOf(object);
    for (std::size_t i = 0; i + 2 < tri_verts.size(); i += 3) {
      const V3 a = pose.ToWorld((tri_verts[i] - centre) * scale);
      const V3 b = pose.ToWorld((tri_verts[i + 1] - centre) * scale);
      const V3 c = pose.ToWorld((tri_verts[i + 2] - centre) * scale);
      out->push_back({a, b - a, c - a, index});
    }
  } catch (const std::exception& e) {
    return core::InvalidArgument(label + ".path: assimp failed on '" + path.string() + "': " + e.what());
  } catch (...) {
    return core::InvalidArgument(label + ".path: assimp failed on '" + path.string() + "'");
  }
  return core::Status::Ok();
}

core::StatusOr<World> BuildWorld(const Scene& scene) {
  World world;
  std::vector<Triangle> triangles;
  for (int i = 0; i < static_cast<int>(scene.objects.size()); ++i) {
    const Object& o = scene.objects[i];
    Pose pose = PoseOf(o);
    world.object_poses.push_back(pose);
    using K = Object::Kind;
    switch (o.kind) {
      case K::kPlane:
      case K::kBox:
      case K::kSphere:
      case K::kCylinder: {
        Primitive p;
        p.kind = o.kind;
        p.object = i;
        p.pose = pose;
        p.half = V3(o.size) * 0.5;
        p.radius = o.radius;
        p.half_length = 0.5 * o.length;
        world.primitives.push_back(p);
        break;
      }
      case K::kHeightField: {
        const std::uint64_t seed = o.seed != 0 ? o.seed : HashCombine(scene.seed, 2 * static_cast<std::uint64_t>(i) + 2);
        TessellateHeightField(o, i, seed, &triangles);
        break;
      }
      case K::kMesh:
        SLTUNE_RETURN_IF_ERROR(
            LoadMeshTriangles(o, i, scene.base_dir, scene.mesh_folders.get(), &triangles));
        break;
    }
  }
  world.bvh.Build(std::move(triangles));
  return world;
}

}  // namespace sltune::devices::sim::internal
