#include "sltune/report/files.h"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace sltune::report {
namespace {

core::Status WriteError(const std::string& message, int error) {
  if (error == ENOSPC || error == EDQUOT) return core::ResourceExhausted(message);
  return core::Internal(message);
}

}  // namespace

core::StatusOr<std::string> ReadTextFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return core::NotFound("cannot read " + path.string() + ": " + std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return core::NotFound("cannot read " + path.string());
  return text.str();
}

core::Status WriteTextFile(const std::filesystem::path& path, const std::string& bytes) {
  const std::filesystem::path temporary = path.string() + ".tmp";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out)
      return WriteError("cannot write " + path.string() + ": " + std::strerror(errno), errno);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out.flush())
      return WriteError("cannot write " + path.string() + ": " + std::strerror(errno), errno);
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error)
    return WriteError("cannot write " + path.string() + ": " + error.message(), error.value());
  return core::Status::Ok();
}

core::Status MakeDirectories(const std::filesystem::path& dir) {
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error)
    return WriteError("cannot create " + dir.string() + ": " + error.message(), error.value());
  return core::Status::Ok();
}

}  // namespace sltune::report
