// A session folder of the state directory, as sltuned reads it at start:
// session.json, status.json and progress.jsonl (SessionStore::Open), then the
// stored spec resolved for its rig. The input holds the three files separated
// by NUL bytes (a part left out: that file is missing). Properties: no crash;
// a refusal says why; a loaded folder's spec resolves or is refused with a
// message (never a throw).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz/fuzz_checks.h"
#include "spec_convert.h"
#include "state_store.h"

namespace {

namespace fs = std::filesystem;

// A folder of this process's own, removed at exit (a plain array: it must
// outlive the static destructors that run before the atexit handler).
char g_root[4096];

const fs::path& SessionDir() {
  static const fs::path dir = [] {
    const std::string pattern = (fs::temp_directory_path() / "sltune-fuzz-XXXXXX").string();
    if (pattern.size() >= sizeof g_root) sltune::fuzz::Fail("TMPDIR is too long", pattern);
    pattern.copy(g_root, pattern.size());
    if (::mkdtemp(g_root) == nullptr) sltune::fuzz::Fail("mkdtemp failed", pattern);
    std::atexit([] {
      std::error_code ignored;
      fs::remove_all(g_root, ignored);
    });
    return fs::path(g_root) / "s-fuzz";
  }();
  return dir;
}

void WritePart(const fs::path& path, const std::vector<std::string_view>& parts, std::size_t index) {
  std::error_code ignored;
  fs::remove(path, ignored);
  if (index >= parts.size()) return;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(parts[index].data(), static_cast<std::streamsize>(parts[index].size()));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> parts;
  for (std::size_t start = 0; parts.size() < 3;) {
    const std::size_t end = input.find('\0', start);
    parts.push_back(input.substr(start, end == std::string_view::npos ? std::string_view::npos : end - start));
    if (end == std::string_view::npos) break;
    start = end + 1;
  }
  const fs::path& dir = SessionDir();
  std::error_code ignored;
  fs::remove_all(dir, ignored);
  fs::create_directories(dir);
  WritePart(dir / "session.json", parts, 0);
  WritePart(dir / "status.json", parts, 1);
  WritePart(dir / "progress.jsonl", parts, 2);

  sltune::server::SessionStore::Loaded loaded;
  auto store = sltune::server::SessionStore::Open(dir, &loaded);
  if (!store.ok()) {
    sltune::fuzz::CheckMessage(store.status().message());
    return 0;
  }
  const auto& meta = loaded.meta;
  auto fitted = sltune::server::ResolveStoredSpec(meta.spec, meta.rig, meta.projector_columns, meta.camera_width,
                                                  meta.camera_height);
  if (!fitted.ok()) sltune::fuzz::CheckMessage(fitted.status().message());
  return 0;
}
