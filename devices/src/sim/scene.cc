// The scene description: range checks (Scene::Check), the JSON scene-file
// reader and the presets. docs/virtual-rig.md lists every field.
#include <fcntl.h>

#include <cmath>
#include <filesystem>
#include <set>

#include <nlohmann/json.hpp>

#include "presets.h"
#include "sltune/core/json_input.h"
#include "sltune/core/shown.h"
#include "sltune/core/pattern_set.h"
#include "sltune/devices/sim/scene.h"

namespace sltune::devices::sim {

namespace {

using json = nlohmann::json;

// "field must be in [lo, hi], got v" (open bounds with '(' / ')').
core::Status InRange(const std::string& field, double v, double lo, double hi, bool lo_open = false,
                     bool hi_open = false) {
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  if (ok) return core::Status::Ok();
  return core::InvalidArgument(field + " must be in " + (lo_open ? "(" : "[") + core::FormatNumber(lo) + ", " + core::FormatNumber(hi) +
                               (hi_open ? ")" : "]") + ", got " + core::FormatNumber(v));
}

core::Status Finite3(const std::string& field, const Vec3& v, double limit) {
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(v[i]) || std::abs(v[i]) > limit)
      return core::InvalidArgument(field + "[" + std::to_string(i) + "] must be finite with magnitude <= " +
                                   core::FormatNumber(limit) + ", got " + core::FormatNumber(v[i]));
  return core::Status::Ok();
}

core::Status CheckTexture(const std::string& f, const Texture& t) {
  SLTUNE_RETURN_IF_ERROR(InRange(f + ".value", t.value, 0, 1));
  SLTUNE_RETURN_IF_ERROR(InRange(f + ".low", t.low, 0, 1));
  SLTUNE_RETURN_IF_ERROR(InRange(f + ".high", t.high, t.low, 1));
  SLTUNE_RETURN_IF_ERROR(InRange(f + ".cell", t.cell, 0, 100, true));
  SLTUNE_RETURN_IF_ERROR(InRange(f + ".octaves", t.octaves, 1, 8));
  SLTUNE_RETURN_IF_ERROR(InRange(f + ".squares[0]", t.squares[0], 2, 32));
  SLTUNE_RETURN_IF_ERROR(InRange(f + ".squares[1]", t.squares[1], 2, 32));
  SLTUNE_RETURN_IF_ERROR(InRange(f + ".square", t.square, 0, 100, true));
  // Up to half a square: one edge's ramp never reaches the next edge's.
  if (t.edge) SLTUNE_RETURN_IF_ERROR(InRange(f + ".edge", *t.edge, 0, 0.5 * t.square));
  return core::Status::Ok();
}

core::Status CheckPoses(const std::string& f, const Object& o) {
  if (o.poses.size() > static_cast<std::size_t>(kMaxScriptedPoses))
    return core::InvalidArgument(f + ".poses must list 1 to " + std::to_string(kMaxScriptedPoses) + " poses, got " +
                                 std::to_string(o.poses.size()));
  for (std::size_t p = 0; p < o.poses.size(); ++p) {
    const std::string g = f + ".poses[" + std::to_string(p) + "]";
    SLTUNE_RETURN_IF_ERROR(Finite3(g + ".center", o.poses[p].center, 1e6));
    SLTUNE_RETURN_IF_ERROR(Finite3(g + ".rotation_deg", o.poses[p].rotation_deg, 1e6));
  }
  return core::Status::Ok();
}

core::Status CheckObject(const std::string& f, const Object& o) {
  if (o.kind == Object::Kind::kMesh && o.path.empty())
    return core::InvalidArgument(f + ".path must name a mesh file (any format assimp reads)");
  SLTUNE_RETURN_IF_ERROR(Finite3(f + ".center", o.center, 1e6));
  SLTUNE_RETURN_IF_ERROR(Finite3(f + ".rotation_deg", o.rotation_deg, 1e6));
  SLTUNE_RETURN_IF_ERROR(CheckPoses(f, o));
  SLTUNE_RETURN_IF_ERROR(CheckTexture(f + ".material.albedo", o.material.albedo));
  SLTUNE_RETURN_IF_ERROR(InRange(f + ".material.indirect", o.material.indirect, 0, 1));
  using K = Object::Kind;
  switch (o.kind) {
    case K::kPlane:
      if (o.size[0] == 0.0 && o.size[1] == 0.0) break;  // infinite
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".size[0]", o.size[0], 0, 1e6, true));
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".size[1]", o.size[1], 0, 1e6, true));
      break;
    case K::kBox:
      for (int i = 0; i < 3; ++i)
        SLTUNE_RETURN_IF_ERROR(InRange(f + ".size[" + std::to_string(i) + "]", o.size[i], 0, 1e6, true));
      break;
    case K::kSphere: SLTUNE_RETURN_IF_ERROR(InRange(f + ".radius", o.radius, 0, 1e4, true)); break;
    case K::kCylinder:
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".radius", o.radius, 0, 1e4, true));
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".length", o.length, 0, 1e4, true));
      break;
    case K::kHeightField:
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".size[0]", o.size[0], 0, 1e6, true));
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".size[1]", o.size[1], 0, 1e6, true));
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".amplitude", o.amplitude, -1e4, 1e4));
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".wavelength", o.wavelength, 0, 1e6, true));
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".resolution[0]", o.resolution[0], 1, 2048));
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".resolution[1]", o.resolution[1], 1, 2048));
      break;
    case K::kMesh:
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".scale", o.scale, 0, 1e9, true));
      SLTUNE_RETURN_IF_ERROR(InRange(f + ".fit_size", o.fit_size, 0, 1e4));
      break;
  }
  return core::Status::Ok();
}

// Reads the fields of one JSON object, remembering which keys were read so
// that unknown (misspelt) keys are refused by Done().
class Fields {
 public:
  Fields(const json& j, std::string path) : j_(j), path_(std::move(path)) {}

  std::string Name(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  const json* Find(const std::string& key) {
    known_.insert(key);
    const auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  void Allow(const std::string& key) { known_.insert(key); }

  void Double(const std::string& key, double* out) {
    const json* v = Find(key);
    if (!v || !status_.ok()) return;
    if (!v->is_number()) return Fail(Name(key) + " must be a number, got " + core::ShownJson(*v));
    *out = v->get<double>();
  }
  void OptDouble(const std::string& key, std::optional<double>* out) {
    const json* v = Find(key);
    if (!v || !status_.ok()) return;
    if (v->is_null()) {
      out->reset();
      return;
    }
    if (!v->is_number()) return Fail(Name(key) + " must be a number or null (default), got " + core::ShownJson(*v));
    *out = v->get<double>();
  }
  void Int(const std::string& key, int* out) {
    const json* v = Find(key);
    if (!v || !status_.ok()) return;
    if (!v->is_number_integer()) return Fail(Name(key) + " must be an integer, got " + core::ShownJson(*v));
    const auto x = v->get<std::int64_t>();
    if (x < -1000000000 || x > 1000000000) return Fail(Name(key) + " is out of range, got " + core::ShownJson(*v));
    *out = static_cast<int>(x);
  }
  void Uint64(const std::string& key, std::uint64_t* out) {
    const json* v = Find(key);
    if (!v || !status_.ok()) return;
    if (!v->is_number_unsigned() && !(v->is_number_integer() && v->get<std::int64_t>() >= 0))
      return Fail(Name(key) + " must be a non-negative integer, got " + core::ShownJson(*v));
    *out = v->get<std::uint64_t>();
  }
  void Bool(const std::string& key, bool* out) {
    const json* v = Find(key);
    if (!v || !status_.ok()) return;
    if (!v->is_boolean()) return Fail(Name(key) + " must be true or false, got " + core::ShownJson(*v));
    *out = v->get<bool>();
  }
  void String(const std::string& key, std::string* out) {
    const json* v = Find(key);
    if (!v || !status_.ok()) return;
    if (!v->is_string()) return Fail(Name(key) + " must be a string, got " + core::ShownJson(*v));
    *out = v->get<std::string>();
  }
  // An array of min_len..3 numbers; missing trailing entries keep their value.
  void Vector(const std::string& key, Vec3* out, int min_len, int max_len) {
    const json* v = Find(key);
    if (!v || !status_.ok()) return;
    const std::string want = min_len == max_len ? std::to_string(min_len) : std::to_string(min_len) + " or " +
                                                                               std::to_string(max_len);
    if (!v->is_array() || static_cast<int>(v->size()) < min_len || static_cast<int>(v->size()) > max_len)
      return Fail(Name(key) + " must be an array of " + want + " numbers, got " + core::ShownJson(*v));
    for (std::size_t i = 0; i < v->size(); ++i) {
      if (!(*v)[i].is_number()) return Fail(Name(key) + "[" + std::to_string(i) + "] must be a number, got " + core::ShownJson((*v)[i]));
      (*out)[i] = (*v)[i].get<double>();
    }
  }
  void Int2(const std::string& key, std::array<int, 2>* out) {
    const json* v = Find(key);
    if (!v || !status_.ok()) return;
    if (!v->is_array() || v->size() != 2 || !(*v)[0].is_number_integer() || !(*v)[1].is_number_integer())
      return Fail(Name(key) + " must be an array of 2 integers, got " + core::ShownJson(*v));
    for (int i = 0; i < 2; ++i) {
      const auto x = (*v)[i].get<std::int64_t>();
      (*out)[i] = static_cast<int>(std::clamp<std::int64_t>(x, -1000000000, 1000000000));
    }
  }
  // A nested object (nullptr when absent; an error when not an object).
  const json* Object(const std::string& key) {
    const json* v = Find(key);
    if (!v || !status_.ok()) return nullptr;
    if (!v->is_object()) {
      Fail(Name(key) + " must be an object {...}, got " + core::ShownJson(*v));
      return nullptr;
    }
    return v;
  }
  void Merge(const core::Status& s) {
    if (status_.ok() && !s.ok()) status_ = s;
  }
  void Fail(const std::string& message) {
    if (status_.ok()) status_ = core::InvalidArgument(message);
  }
  // The first error, or unknown keys.
  core::Status Done(const std::string& what) {
    if (!status_.ok()) return status_;
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (known_.count(it.key())) continue;
      std::string list;
      for (const std::string& k : known_) list += (list.empty() ? "" : ", ") + k;
      return core::InvalidArgument(Name(core::ShownBare(it.key())) + " is not a field of " + what + " (fields: " + list + ")");
    }
    return core::Status::Ok();
  }
  const core::Status& status() const { return status_; }

 private:
  const json& j_;
  std::string path_;
  std::set<std::string> known_;
  core::Status status_;
};

core::Status ReadTexture(const json& j, const std::string& path, Texture* t) {
  if (j.is_number()) {
    t->kind = Texture::Kind::kConstant;
    t->value = j.get<double>();
    return core::Status::Ok();
  }
  if (!j.is_object())
    return core::InvalidArgument(path + " must be a number (constant albedo) or a texture object, got " + core::ShownJson(j));
  Fields f(j, path);
  std::string type = "constant";
  f.String("type", &type);
  if (type == "constant") t->kind = Texture::Kind::kConstant;
  else if (type == "checker") t->kind = Texture::Kind::kChecker;
  else if (type == "random") t->kind = Texture::Kind::kRandom;
  else if (type == "chessboard") t->kind = Texture::Kind::kChessboard;
  else
    f.Fail(path + ".type must be \"constant\", \"checker\", \"random\" or \"chessboard\", got " +
           core::Shown(type));
  if (t->kind == Texture::Kind::kConstant) {
    f.Double("value", &t->value);
  } else if (t->kind == Texture::Kind::kChessboard) {
    f.Double("low", &t->low);
    f.Double("high", &t->high);
    f.Int2("squares", &t->squares);
    f.Double("square", &t->square);
    f.OptDouble("edge", &t->edge);
  } else {
    f.Double("low", &t->low);
    f.Double("high", &t->high);
    f.Double("cell", &t->cell);
    if (t->kind == Texture::Kind::kRandom) {
      f.Int("octaves", &t->octaves);
      f.Uint64("seed", &t->seed);
    }
  }
  return f.Done("a " + type + " texture");
}

core::Status ReadMaterial(const json& j, const std::string& path, Material* m) {
  if (!j.is_object()) return core::InvalidArgument(path + " must be an object {\"albedo\": ..., \"indirect\": ...}");
  Fields f(j, path);
  if (const json* a = f.Find("albedo"); a && f.status().ok()) f.Merge(ReadTexture(*a, path + ".albedo", &m->albedo));
  f.Double("indirect", &m->indirect);
  return f.Done("a material");
}

// "poses": [{"center": [...], "rotation_deg": [...]}, ...]; a field a pose
// leaves out is the object's own (read before the poses).
core::Status ReadPoses(const json& j, const std::string& path, Object* o) {
  if (!j.is_array() || j.empty() || j.size() > static_cast<std::size_t>(kMaxScriptedPoses))
    return core::InvalidArgument(path + " must be an array of 1 to " + std::to_string(kMaxScriptedPoses) +
                                 " poses {\"center\": [x, y, z], \"rotation_deg\": [rx, ry, rz]}, got " +
                                 core::ShownJson(j));
  for (std::size_t p = 0; p < j.size(); ++p) {
    const std::string g = path + "[" + std::to_string(p) + "]";
    if (!j[p].is_object())
      return core::InvalidArgument(g + " must be an object {\"center\": ..., \"rotation_deg\": ...}, got " +
                                   core::ShownJson(j[p]));
    ObjectPose pose{o->center, o->rotation_deg};
    Fields f(j[p], g);
    f.Vector("center", &pose.center, 3, 3);
    f.Vector("rotation_deg", &pose.rotation_deg, 3, 3);
    SLTUNE_RETURN_IF_ERROR(f.Done("a pose"));
    o->poses.push_back(pose);
  }
  return core::Status::Ok();
}

core::Status ReadObject(const json& j, const std::string& path, Object* o) {
  if (!j.is_object()) return core::InvalidArgument(path + " must be an object {\"type\": ..., ...}");
  Fields f(j, path);
  std::string type;
  f.String("type", &type);
  if (!f.status().ok()) return f.status();
  using K = Object::Kind;
  if (type == "plane") o->kind = K::kPlane;
  else if (type == "box") o->kind = K::kBox;
  else if (type == "sphere") o->kind = K::kSphere;
  else if (type == "cylinder") o->kind = K::kCylinder;
  else if (type == "heightfield") o->kind = K::kHeightField;
  else if (type == "mesh") o->kind = K::kMesh;
  else
    return core::InvalidArgument(path + ".type must be one of plane, box, sphere, cylinder, heightfield, mesh; got " +
                                 (type.empty() ? std::string("nothing") : core::Shown(type)));
  f.String("name", &o->name);
  f.Vector("center", &o->center, 3, 3);
  f.Vector("rotation_deg", &o->rotation_deg, 3, 3);
  if (const json* m = f.Find("material"); m && f.status().ok()) f.Merge(ReadMaterial(*m, path + ".material", &o->material));
  if (const json* poses = f.Find("poses"); poses && f.status().ok()) f.Merge(ReadPoses(*poses, path + ".poses", o));
  switch (o->kind) {
    case K::kPlane: f.Vector("size", &o->size, 2, 2); break;
    case K::kBox: f.Vector("size", &o->size, 3, 3); break;
    case K::kSphere: f.Double("radius", &o->radius); break;
    case K::kCylinder:
      f.Double("radius", &o->radius);
      f.Double("length", &o->length);
      break;
    case K::kHeightField:
      f.Vector("size", &o->size, 2, 2);
      f.Double("amplitude", &o->amplitude);
      f.Double("wavelength", &o->wavelength);
      f.Int2("resolution", &o->resolution);
      f.Uint64("seed", &o->seed);
      break;
    case K::kMesh:
      f.String("path", &o->path);
      f.Double("scale", &o->scale);
      f.Double("fit_size", &o->fit_size);
      break;
  }
  return f.Done("a " + type);
}

core::Status ReadCamera(const json& j, CameraModel* c) {
  Fields f(j, "camera");
  f.Int("width", &c->width);
  f.Int("height", &c->height);
  f.Double("fx", &c->fx);
  f.Double("fy", &c->fy);
  f.OptDouble("cx", &c->cx);
  f.OptDouble("cy", &c->cy);
  f.Int("bits", &c->bits);
  f.Double("exposure", &c->exposure);
  f.Double("gain", &c->gain);
  f.Double("gamma", &c->gamma);
  f.Double("full_well", &c->full_well);
  f.Bool("shot_noise", &c->shot_noise);
  f.Double("read_noise", &c->read_noise);
  f.Double("lens_blur", &c->lens_blur);
  f.Double("vignetting", &c->vignetting);
  f.Int("texture_samples", &c->texture_samples);
  return f.Done("camera");
}

core::Status ReadProjector(const json& j, ProjectorModel* p) {
  Fields f(j, "projector");
  f.Int("columns", &p->columns);
  f.Int("rows", &p->rows);
  f.Double("fx", &p->fx);
  f.Double("fy", &p->fy);
  f.OptDouble("cx", &p->cx);
  f.OptDouble("cy", &p->cy);
  f.Vector("position", &p->position, 3, 3);
  f.Vector("rotation_deg", &p->rotation_deg, 3, 3);
  f.Double("power", &p->power);
  f.Int("bits", &p->bits);
  f.Double("gamma", &p->gamma);
  f.Double("black_level", &p->black_level);
  f.Double("defocus", &p->defocus);
  f.Double("focus_distance", &p->focus_distance);
  f.Double("defocus_slope", &p->defocus_slope);
  return f.Done("projector");
}

core::Status Annotate(const core::Status& s, const std::string& prefix) {
  if (s.ok()) return s;
  return core::Status(s.code(), prefix + ": " + s.message());
}

}  // namespace

core::Status Scene::Check() const {
  const CameraModel& c = camera;
  SLTUNE_RETURN_IF_ERROR(InRange("camera.width", c.width, 8, 8192));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.height", c.height, 8, 8192));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.fx", c.fx, 0, 1e6, true));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.fy", c.fy, 0, 1e6, true));
  if (c.cx) SLTUNE_RETURN_IF_ERROR(InRange("camera.cx", *c.cx, -1e6, 1e6));
  if (c.cy) SLTUNE_RETURN_IF_ERROR(InRange("camera.cy", *c.cy, -1e6, 1e6));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.bits", c.bits, 1, 16));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.exposure", c.exposure, 0, 1e6, true));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.gain", c.gain, 0, 1e6, true));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.gamma", c.gamma, 0.1, 10));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.full_well", c.full_well, 1, 1e9));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.read_noise", c.read_noise, 0, 1e6));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.lens_blur", c.lens_blur, 0, 50));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.vignetting", c.vignetting, 0, 1));
  SLTUNE_RETURN_IF_ERROR(InRange("camera.texture_samples", c.texture_samples, 1, 8));

  const ProjectorModel& p = projector;
  SLTUNE_RETURN_IF_ERROR(InRange("projector.columns", p.columns, core::kMinColumns, core::kMaxColumns));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.rows", p.rows, 1, 8192));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.fx", p.fx, 0, 1e6, true));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.fy", p.fy, 0, 1e6, true));
  if (p.cx) SLTUNE_RETURN_IF_ERROR(InRange("projector.cx", *p.cx, -1e6, 1e6));
  if (p.cy) SLTUNE_RETURN_IF_ERROR(InRange("projector.cy", *p.cy, -1e6, 1e6));
  SLTUNE_RETURN_IF_ERROR(Finite3("projector.position", p.position, 1e6));
  SLTUNE_RETURN_IF_ERROR(Finite3("projector.rotation_deg", p.rotation_deg, 1e6));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.power", p.power, 0, 1e6));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.bits", p.bits, 1, 16));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.gamma", p.gamma, 0.1, 10));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.black_level", p.black_level, 0, 1, false, true));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.defocus", p.defocus, 0, 100));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.focus_distance", p.focus_distance, 0, 1e6, true));
  SLTUNE_RETURN_IF_ERROR(InRange("projector.defocus_slope", p.defocus_slope, 0, 1e4));

  SLTUNE_RETURN_IF_ERROR(InRange("ambient", ambient, 0, 1e6));
  SLTUNE_RETURN_IF_ERROR(InRange("indirect.radius_x", indirect.radius_x, 0, 1000));
  SLTUNE_RETURN_IF_ERROR(InRange("indirect.radius_y", indirect.radius_y, 0, 1000));
  if (objects.empty() || objects.size() > 10000)
    return core::InvalidArgument("objects must list 1 to 10000 objects, got " + std::to_string(objects.size()));
  int posed = -1;  // the first object with poses
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const std::string f = "objects[" + std::to_string(i) + "]";
    SLTUNE_RETURN_IF_ERROR(CheckObject(f, objects[i]));
    if (objects[i].poses.empty()) continue;
    if (posed < 0) {
      posed = static_cast<int>(i);
    } else if (objects[i].poses.size() != objects[static_cast<std::size_t>(posed)].poses.size()) {
      return core::InvalidArgument(f + ".poses lists " + std::to_string(objects[i].poses.size()) +
                                   " poses, objects[" + std::to_string(posed) + "].poses " +
                                   std::to_string(objects[static_cast<std::size_t>(posed)].poses.size()) +
                                   ": every object with poses must have the same number (one per capture pose)");
    }
  }
  return core::Status::Ok();
}

int Scene::scripted_poses() const {
  for (const Object& o : objects)
    if (!o.poses.empty()) return static_cast<int>(o.poses.size());
  return 0;
}

Scene Scene::AtPose(int pose) const {
  Scene placed = *this;
  if (pose < 0) return placed;
  for (Object& o : placed.objects) {
    if (o.poses.empty()) continue;
    o.center = o.poses[static_cast<std::size_t>(pose)].center;
    o.rotation_deg = o.poses[static_cast<std::size_t>(pose)].rotation_deg;
    o.poses.clear();
  }
  return placed;
}

core::StatusOr<Scene> ParseScene(std::string_view json_text, std::string_view source, std::string_view base_dir) {
  const std::string src(source);
  auto parsed = core::ParseJsonInput(json_text);
  if (!parsed.ok()) return core::InvalidArgument(src + ": " + parsed.status().message());
  const json& j = *parsed;
  if (!j.is_object()) return core::InvalidArgument(src + ": the top level must be an object {...}");
  Scene scene;
  scene.base_dir = std::string(base_dir);
  Fields f(j, "");
  f.Allow("description");
  if (const json* d = f.Find("description"); d && !d->is_string()) f.Fail("description must be a string");
  f.String("name", &scene.name);
  f.Uint64("seed", &scene.seed);
  if (const json* c = f.Object("camera")) f.Merge(ReadCamera(*c, &scene.camera));
  if (const json* p = f.Object("projector")) f.Merge(ReadProjector(*p, &scene.projector));
  f.Double("ambient", &scene.ambient);
  if (const json* in = f.Object("indirect")) {
    Fields g(*in, "indirect");
    g.Double("radius_x", &scene.indirect.radius_x);
    g.Double("radius_y", &scene.indirect.radius_y);
    f.Merge(g.Done("indirect"));
  }
  if (const json* objs = f.Find("objects"); objs && f.status().ok()) {
    if (!objs->is_array()) {
      f.Fail("objects must be an array of objects, got " + core::ShownJson(*objs));
    } else {
      for (std::size_t i = 0; i < objs->size() && f.status().ok(); ++i) {
        Object o;
        f.Merge(ReadObject((*objs)[i], "objects[" + std::to_string(i) + "]", &o));
        scene.objects.push_back(std::move(o));
      }
    }
  } else if (!objs && f.status().ok()) {
    f.Fail("objects is missing: a scene needs at least one object");
  }
  SLTUNE_RETURN_IF_ERROR(Annotate(f.Done("a scene"), src));
  SLTUNE_RETURN_IF_ERROR(Annotate(scene.Check(), src));
  return scene;
}

std::vector<std::string> PresetNames() {
  std::vector<std::string> names;
  for (int i = 0; i < internal::kNumEmbeddedPresets; ++i) names.emplace_back(internal::kEmbeddedPresets[i].name);
  return names;
}

std::string PresetNameList() {
  std::string list;
  for (const std::string& n : PresetNames()) list += (list.empty() ? "" : ", ") + n;
  return list;
}

core::StatusOr<std::string> PresetText(std::string_view name) {
  for (int i = 0; i < internal::kNumEmbeddedPresets; ++i)
    if (name == internal::kEmbeddedPresets[i].name) return std::string(internal::kEmbeddedPresets[i].text);
  return core::NotFound("no preset '" + std::string(name) + "' (presets: " + PresetNameList() + ")");
}

core::StatusOr<Scene> LoadScene(std::string_view what) {
  namespace fs = std::filesystem;
  const std::string w(what);
  if (auto text = PresetText(w); text.ok()) {
    auto scene = ParseScene(*text, "preset '" + w + "'", "");
    if (scene.ok() && scene->name.empty()) scene->name = w;
    return scene;
  }
  std::error_code ec;
  const fs::path path(w);
  // One descriptor: what is checked (a regular file, the cap) is what is read.
  // O_NONBLOCK: opening a FIFO must not wait for a writer.
  CheckedFile file =
      ReadOpenFile(UniqueFd(::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY)),
                   kMaxSceneFileBytes);
  if (file.result == CheckedResult::kTooLarge)
    return core::InvalidArgument("scene file '" + w + "' holds more than " +
                                 std::to_string(kMaxSceneFileBytes >> 20) + " MiB");
  if (file.result != CheckedResult::kOk) {
    const std::string list = PresetNameList();
    if (w.find('/') != std::string::npos || path.extension() == ".json")
      return core::NotFound("scene file '" + w + "' does not exist or is not a file");
    return core::InvalidArgument("'" + w + "' is neither a preset (" + list + ") nor a scene file (path to a .json)");
  }
  const fs::path dir = fs::absolute(path, ec).parent_path();
  auto scene = ParseScene(file.bytes, "scene file '" + w + "'", dir.string());
  if (scene.ok() && scene->name.empty()) scene->name = path.stem().string();
  return scene;
}

core::StatusOr<Scene> ParseCheckedSceneFile(std::string_view path,
                                            const CheckedRigSource& checked) {
  const std::string shown = core::Shown(path, core::kMaxShownRigSpecBytes);
  auto scene = ParseScene(checked.scene_text, "scene file " + shown, checked.scene_folder);
  if (!scene.ok()) return scene;
  if (scene->name.empty()) scene->name = std::filesystem::path(std::string(path)).stem().string();
  // Without folders a scene a client named could have assimp open any path.
  scene->mesh_folders =
      checked.folders ? checked.folders
                      : std::make_shared<const ServedFolders>(std::vector<std::filesystem::path>{});
  return scene;
}

}  // namespace sltune::devices::sim
