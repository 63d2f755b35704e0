// The virtual rig's scene: what it models (camera, projector, objects with
// their materials and textures, ambient and indirect light), the embedded
// presets and the scene-file parser (docs/virtual-rig.md, field by field).
// The rig that renders a scene is in virtual_rig.h.
//
// Coordinates: the camera frame is the world frame (OpenCV convention: x right,
// y down, z forward), lengths in metres, angles in degrees, image coordinates
// in pixels with pixel (0, 0)'s centre at (0, 0); projector column n's centre
// is at sub-column coordinate n.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sltune/core/status.h"
#include "sltune/devices/checked_files.h"

namespace sltune::devices::sim {

using Vec3 = std::array<double, 3>;

// Albedo as a solid texture, evaluated at the surface point in the object's
// own frame (metres), so it needs no UV mapping on any primitive or mesh.
struct Texture {
  enum class Kind { kConstant, kChecker, kRandom, kChessboard };
  Kind kind = Kind::kConstant;
  double value = 0.7;  // constant: the albedo, [0, 1]
  double low = 0.1;    // checker / random / chessboard: darkest albedo, [0, 1]
  double high = 0.9;   // checker / random / chessboard: brightest albedo, [low, 1]
  double cell = 0.01;  // checker: square size; random: feature size (m), (0, 100]
  int octaves = 1;     // random: octaves of value noise, each half the size and amplitude, [1, 8]
  std::uint64_t seed = 0;  // random: 0 = derived from the scene seed and the object's index
  // Chessboard: a calibration target in the local (x, y) plane, centred on
  // the local origin: squares[0] x squares[1] squares (each in [2, 32]) of
  // side `square` metres, the one at the most negative x and y `low`, albedo
  // `high` everywhere outside the squares (the margin a detector needs).
  // Across every square edge the albedo ramps linearly over `edge` metres,
  // centred on the edge (default square / 40; [0, square / 2]): a printed
  // board through a slightly soft lens, and no aliasing of one ray per pixel.
  std::array<int, 2> squares{8, 6};
  double square = 0.03;
  std::optional<double> edge;
  double chessboard_edge() const { return edge.value_or(square / 40.0); }
};

struct Material {
  Texture albedo;
  // Fraction of the incident projector light that enters the material and
  // re-emerges spread over neighbouring pixels (Scene::indirect), [0, 1].
  // 0 (default) = purely direct reflection.
  double indirect = 0.0;
};

// Where an object is in one scripted pose of its scene (Object::poses).
struct ObjectPose {
  Vec3 center{0.0, 0.0, 1.0};        // m, in the camera frame
  Vec3 rotation_deg{0.0, 0.0, 0.0};  // R = Rz * Ry * Rx (x first), degrees
};

inline constexpr int kMaxScriptedPoses = 64;

struct Object {
  enum class Kind { kPlane, kBox, kSphere, kCylinder, kHeightField, kMesh };
  Kind kind = Kind::kPlane;
  std::string name;                  // free text, used in messages
  Vec3 center{0.0, 0.0, 1.0};        // m, in the camera frame
  Vec3 rotation_deg{0.0, 0.0, 0.0};  // R = Rz * Ry * Rx (x first), degrees
  // plane: [width, height, -] along local x, y (0, 0 = infinite plane; normal
  // local z); box: full extents along local x, y, z; heightfield: [width,
  // height, -] of its base rectangle.
  Vec3 size{0.0, 0.0, 0.0};
  double radius = 0.1;  // sphere, cylinder (m)
  double length = 0.2;  // cylinder: along local y, capped (m)
  // Height field: z_local = -amplitude * noise(x, y) over its base rectangle
  // (towards the camera when unrotated), noise in [0, 1] with features of
  // `wavelength`, tessellated into resolution[0] x resolution[1] cells.
  double amplitude = 0.02;  // m
  double wavelength = 0.1;  // m
  std::array<int, 2> resolution{96, 96};
  std::uint64_t seed = 0;  // height field noise; 0 = derived from the scene seed
  // Mesh: any format assimp reads (OBJ, PLY, OFF, STL, Collada, ...). Path
  // absolute or relative to the scene file's directory. The mesh's bounding
  // box is centred on `center`; scaled by `scale`, or to a largest extent of
  // `fit_size` metres when fit_size > 0.
  std::string path;
  double scale = 1.0;
  double fit_size = 0.0;
  Material material;
  // Scripted poses (a calibration target moved in front of the rig): empty =
  // the object stays at center / rotation_deg; otherwise 1 to
  // kMaxScriptedPoses, the same number for every object that has any. A
  // capture at pose p (CaptureOptions::pose) renders the object at poses[p].
  std::vector<ObjectPose> poses;
};

struct CameraModel {
  int width = 640;
  int height = 480;
  double fx = 600.0, fy = 600.0;  // focal lengths (pixels)
  std::optional<double> cx, cy;   // principal point (pixels); default: the image centre
  int bits = 8;                   // quantisation, [1, 16]: levels = 2^bits
  double exposure = 1.0;          // scales scene radiance, (0, 1e6]
  double gain = 1.0;              // scales the signal and its noise, (0, 1e6]
  double gamma = 1.0;             // response: out = v^(1/gamma), [0.1, 10]
  double full_well = 10000.0;     // electrons at full scale (gain 1), [1, 1e9]
  bool shot_noise = false;        // Poisson shot noise (Gaussian approximation)
  double read_noise = 0.0;        // Gaussian read noise, electrons rms, [0, 1e6]
  double lens_blur = 0.0;         // Gaussian lens blur sigma (pixels), [0, 50]
  double vignetting = 0.0;        // 0 = none, 1 = full cos^4 fall-off, [0, 1]
  // The albedo is averaged over texture_samples^2 rays spread evenly over the
  // pixel's area, as a sensor integrates its pixel; 1 = the pixel centre's
  // ray only (point sampling, which aliases texture edges). Depth, the
  // projector coordinate and the lighting stay the centre ray's. [1, 8].
  int texture_samples = 1;
};

struct ProjectorModel {
  int columns = 1024;  // N
  int rows = 768;
  double fx = 850.0, fy = 850.0;           // focal lengths (projector pixels)
  std::optional<double> cx, cy;            // principal point; default: the frame centre
  Vec3 position{0.1, 0.0, 0.0};            // centre in the camera frame (m): the baseline
  Vec3 rotation_deg{0.0, -5.710593, 0.0};  // projector-to-camera rotation, R = Rz * Ry * Rx
  double power = 1.0;                      // irradiance of a white frame at 1 m, facing, [0, 1e6]
  int bits = 8;                            // input quantisation of pattern values, [1, 16]
  double gamma = 1.0;           // response: radiance = black + (1 - black) * q^gamma, [0.1, 10]
  double black_level = 0.0;     // radiance of a black input relative to white, [0, 1)
  double defocus = 0.0;         // Gaussian blur sigma at the focus distance (columns), [0, 100]
  double focus_distance = 1.0;  // m from the projector, (0, 1e6]
  double defocus_slope = 0.0;   // extra sigma per dioptre |1/d - 1/focus| (columns * m), [0, 1e4]
};

struct IndirectModel {
  // Decay length of the spread (exponential kernel, two-sided) along camera
  // rows and columns (pixels), [0, 1000]; 0 = no spread along that axis.
  double radius_x = 12.0;
  double radius_y = 12.0;
};

struct Scene {
  std::string name;
  std::uint64_t seed = 1;  // textures, height fields and noise
  CameraModel camera;
  ProjectorModel projector;
  double ambient = 0.0;         // ambient irradiance, in units of projector power at 1 m, [0, 1e6]
  IndirectModel indirect;       // used by materials with indirect > 0
  std::vector<Object> objects;  // 1 to 10000 objects
  std::string base_dir;         // directory relative mesh paths start from ("" = cwd)
  // Set for a scene a client named (ParseCheckedSceneFile): its meshes must lie
  // inside these folders and are read beneath their descriptors, at most
  // kMaxMeshFileBytes each. Null: mesh paths are opened as written.
  std::shared_ptr<const ServedFolders> mesh_folders;

  // Validates every field against the ranges above; the message names the
  // field ("objects[2].radius must be in (0, 1e4], got -1").
  core::Status Check() const;
  // The number of scripted poses: that of the objects with poses, 0 if none has any.
  int scripted_poses() const;
  // The scene with every object that has poses moved to its pose `pose`
  // (in [0, scripted_poses() - 1]), and no poses left; -1 = this scene as is.
  Scene AtPose(int pose) const;
};

// The preset names, those embedded from devices/sim/presets/*.json (board,
// board_real, calib, calib_real, corner, models, models_real, objects,
// objects_real, wax).
std::vector<std::string> PresetNames();
// The same, comma-separated, for messages and help: "board, board_real, ...".
std::string PresetNameList();
// The JSON text of a preset (embedded at build time from devices/sim/presets).
core::StatusOr<std::string> PresetText(std::string_view name);

// Parses and checks a scene. `source` names it in messages (a path or
// "preset board"); `base_dir` is where relative mesh paths start.
core::StatusOr<Scene> ParseScene(std::string_view json_text, std::string_view source,
                                 std::string_view base_dir = "");
// A preset name or the path of a scene JSON file (a regular file of at most
// kMaxSceneFileBytes, checked and read through one descriptor).
core::StatusOr<Scene> LoadScene(std::string_view what);
// The scene file `path` from the bytes its opener checked and read (the
// daemon's scene_dirs rule): never reopened by name; its meshes only inside
// `checked.folders`. Messages show a short prefix of `path`.
core::StatusOr<Scene> ParseCheckedSceneFile(std::string_view path, const CheckedRigSource& checked);

}  // namespace sltune::devices::sim
