// Issue 27, item 2: files checked and read through one descriptor. A path is
// resolved beneath a served folder's descriptor with no symlink followed,
// fstat'ed and read at most a cap; a scene a client named reads its meshes
// the same way, and a replay folder its images.
#include "sltune/devices/checked_files.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "sltune/devices/hw/camera.h"
#include "sltune/devices/rig.h"
#include "sltune/devices/sim/scene.h"
#include "sltune/testing/temp_dir.h"

namespace sltune::devices {
namespace checked_files_test {

namespace fs = std::filesystem;

// A served folder and an outside one under a fresh temporary folder.
class CheckedFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    served_ = root_ / "served";
    outside_ = root_ / "outside";
    fs::create_directories(served_ / "sub");
    fs::create_directories(outside_);
    Write(served_ / "sub" / "a.txt", "inside");
    Write(outside_ / "secret.txt", "SECRET");
  }
  static void Write(const fs::path& path, const std::string& text) {
    std::ofstream(path, std::ios::binary) << text;
  }

  sltune::testing::TempDir dir_{"slt-checked"};
  const fs::path root_ = dir_.path();
  fs::path served_, outside_;
};

TEST_F(CheckedFilesTest, ReadsInsideAndRefusesEscapesKindsAndSizes) {
  const ServedFolders folders({served_});
  CheckedFile ok = folders.ReadFile(served_ / "sub" / "a.txt", 100);
  ASSERT_EQ(ok.result, CheckedResult::kOk);
  EXPECT_EQ(ok.bytes, "inside");
  // A symlink inside to a file inside is what it resolves to.
  fs::create_symlink(served_ / "sub" / "a.txt", served_ / "link-in.txt");
  EXPECT_EQ(folders.ReadFile(served_ / "link-in.txt", 100).bytes, "inside");
  // Escapes: a symlink out, "..", a path outside; existing or not, alike.
  fs::create_symlink(outside_ / "secret.txt", served_ / "link-out.txt");
  EXPECT_EQ(folders.ReadFile(served_ / "link-out.txt", 100).result, CheckedResult::kOutside);
  EXPECT_EQ(folders.ReadFile(served_ / ".." / "outside" / "secret.txt", 100).result,
            CheckedResult::kOutside);
  EXPECT_EQ(folders.ReadFile(outside_ / "secret.txt", 100).result, CheckedResult::kOutside);
  EXPECT_EQ(folders.ReadFile(outside_ / "missing.txt", 100).result, CheckedResult::kOutside);
  EXPECT_EQ(folders.ReadFile("sub/a.txt", 100).result, CheckedResult::kOutside) << "relative";
  EXPECT_EQ(folders.ReadFile(served_, 100).result, CheckedResult::kOutside) << "the folder itself";
  // Inside, the wrong kind or size: a FIFO is refused without waiting for a writer.
  EXPECT_EQ(folders.ReadFile(served_ / "missing.txt", 100).result, CheckedResult::kMissing);
  EXPECT_EQ(folders.ReadFile(served_ / "sub", 100).result, CheckedResult::kWrongKind);
  ASSERT_EQ(::mkfifo((served_ / "fifo").c_str(), 0600), 0);
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(folders.ReadFile(served_ / "fifo", 100).result, CheckedResult::kWrongKind);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  EXPECT_EQ(folders.ReadFile(served_ / "sub" / "a.txt", 5).result, CheckedResult::kTooLarge);
  EXPECT_EQ(folders.ReadFile(served_ / "sub" / "a.txt", 6).bytes, "inside") << "exactly the cap";
  // Folders: a folder inside; a file is the wrong kind; outside is outside.
  CheckedFile folder = folders.OpenFolder(served_ / "sub");
  ASSERT_EQ(folder.result, CheckedResult::kOk);
  EXPECT_TRUE(folder.fd);
  EXPECT_EQ(folders.OpenFolder(served_ / "sub" / "a.txt").result, CheckedResult::kWrongKind);
  EXPECT_EQ(folders.OpenFolder(outside_).result, CheckedResult::kOutside);
  // No folders: nothing is inside.
  EXPECT_EQ(ServedFolders({}).ReadFile(served_ / "sub" / "a.txt", 100).result,
            CheckedResult::kOutside);
}

// The descriptor walk never follows a symlink, with openat2 or without it.
TEST_F(CheckedFilesTest, OpenBeneathFollowsNoSymlinkEitherWay) {
  fs::create_symlink(outside_, served_ / "dir-out");
  fs::create_symlink(served_ / "sub", served_ / "dir-in");
  fs::create_symlink(outside_ / "secret.txt", served_ / "file-out");
  const UniqueFd dir(::open(served_.c_str(), O_PATH | O_DIRECTORY | O_CLOEXEC));
  ASSERT_TRUE(dir);
  for (BeneathResolve resolve : {BeneathResolve::kAuto, BeneathResolve::kComponents}) {
    SCOPED_TRACE(resolve == BeneathResolve::kAuto ? "openat2" : "components");
    EXPECT_TRUE(OpenBeneath(dir.get(), "sub/a.txt", O_RDONLY, resolve));
    for (const char* refused : {"dir-out/secret.txt", "dir-in/a.txt", "file-out",
                                "../outside/secret.txt", "sub/../sub/a.txt"}) {
      EXPECT_FALSE(OpenBeneath(dir.get(), refused, O_RDONLY, resolve)) << refused;
    }
    EXPECT_FALSE(OpenBeneath(dir.get(), (outside_ / "secret.txt").string(), O_RDONLY, resolve))
        << "absolute";
  }
}

// A scene a client named (sim:PATH in a scene dir) reads meshes only inside
// the served folders, as bytes through a descriptor.
TEST_F(CheckedFilesTest, ACheckedScenesMeshesStayInsideTheServedFolders) {
  const std::string quad =
      "v -0.5 -0.5 0\nv 0.5 -0.5 0\nv 0.5 0.5 0\nv -0.5 0.5 0\nf 1 2 3\nf 1 3 4\n";
  Write(served_ / "sub" / "quad.obj", quad);
  Write(outside_ / "quad.obj", quad);
  fs::create_symlink(outside_ / "quad.obj", served_ / "sub" / "link.obj");
  auto scene_with = [](const std::string& mesh_path) {
    return R"({"camera": {"width": 64, "height": 48, "fx": 60, "fy": 60},
      "projector": {"columns": 64, "rows": 48, "fx": 85, "fy": 85},
      "objects": [{"type": "mesh", "path": ")" +
           mesh_path + R"(", "center": [0, 0, 1]}]})";
  };
  auto open = [&](const std::string& mesh_path) {
    auto checked = std::make_shared<CheckedRigSource>();
    checked->scene_text = scene_with(mesh_path);
    checked->scene_folder = (served_ / "sub").string();
    checked->folders = std::make_shared<const ServedFolders>(std::vector<fs::path>{served_});
    RigOpenOptions options;
    options.checked = checked;
    return CreateRig("sim:" + (served_ / "sub" / "scene.json").string(), options);
  };
  auto inside = open("quad.obj");
  ASSERT_TRUE(inside.ok()) << inside.status().ToString();
  EXPECT_EQ((*inside)->Describe().projector_columns, 64);
  auto absolute_inside = open((served_ / "sub" / "quad.obj").string());
  EXPECT_TRUE(absolute_inside.ok()) << absolute_inside.status().ToString();
  for (const std::string& escape :
       {(outside_ / "quad.obj").string(), std::string("../../outside/quad.obj"),
        std::string("link.obj"), std::string("/etc/passwd")}) {
    auto refused = open(escape);
    ASSERT_FALSE(refused.ok()) << escape;
    EXPECT_NE(refused.status().message().find("meshes only inside the daemon's scene_dirs"),
              std::string::npos)
        << refused.status().message();
  }
  auto missing = open("none.obj");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), core::StatusCode::kNotFound) << missing.status().ToString();
}

// A replay folder opened once: a listed image swapped for a symlink out is
// not followed, and reading needs no name beyond the folder's descriptor.
TEST_F(CheckedFilesTest, AReplayFolderIsReadThroughItsDescriptor) {
  const cv::Mat image(4, 6, CV_8UC1, cv::Scalar(40));
  ASSERT_TRUE(cv::imwrite((served_ / "sub" / "a.png").string(), image));
  ASSERT_TRUE(cv::imwrite((served_ / "sub" / "b.png").string(), image));
  ASSERT_TRUE(cv::imwrite((outside_ / "b.png").string(), cv::Mat(4, 6, CV_8UC1, cv::Scalar(200))));
  const ServedFolders folders({served_});
  CheckedFile folder = folders.OpenFolder(served_ / "sub");
  ASSERT_EQ(folder.result, CheckedResult::kOk);
  auto camera = hw::OpenReplayCameraAt(std::move(folder.fd), "sub");
  ASSERT_TRUE(camera.ok()) << camera.status().ToString();
  ASSERT_TRUE((*camera)->Configure({}).ok());
  // Renamed away, the folder is still the one opened.
  fs::rename(served_ / "sub", served_ / "moved");
  fs::remove(served_ / "moved" / "b.png");
  fs::create_symlink(outside_ / "b.png", served_ / "moved" / "b.png");
  auto first = (*camera)->Grab();
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_FLOAT_EQ(first->image.pixels[0], 40.0f / 255.0f);
  auto swapped = (*camera)->Grab();
  EXPECT_FALSE(swapped.ok()) << "followed a symlink out of the folder";
  // Only a PNG reaches OpenCV.
  fs::create_directories(served_ / "fake");
  Write(served_ / "fake" / "c.png", "P5 6 4 255 not a png");
  auto fake = hw::OpenReplayCamera((served_ / "fake").string());
  ASSERT_TRUE(fake.ok()) << fake.status().ToString();
  const core::Status not_png = (*fake)->Configure({});
  EXPECT_NE(not_png.message().find("is not a PNG image"), std::string::npos) << not_png.ToString();
}

}  // namespace checked_files_test
}  // namespace sltune::devices
