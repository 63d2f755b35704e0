// The codes a run tuned, kept in its scratch folder (codes/NAME.json) so a
// later run can scan with them again (--codes-from) instead of tuning them:
// the tuned patterns and decoders do not depend on the calibration or on the
// scan's steps, and their tuning is most of a run's hour. The format is this
// tool's own (a report's scratch, not an API): the patterns' values, the
// decoder's spec and parameters, and the code's facts.
#include "report.h"
#include "sltune/report/files.h"
#include "sltune/report/numbers.h"

namespace sltune::scanning_report {
namespace {

constexpr const char* kFormat = "sltune-scanning-report-code";

std::filesystem::path CodeFile(const std::filesystem::path& dir, const std::string& file) {
  return dir / "codes" / (file + ".json");
}

[[noreturn]] void Refuse(const std::filesystem::path& path, const std::string& why) {
  std::cerr << "--codes-from: " << path.string() << ": " << why << "\n";
  std::exit(1);
}

}  // namespace

void SaveCode(const std::filesystem::path& dir, const Code& code) {
  json j = {{"format", kFormat},
            {"version", 1},
            {"name", code.name},
            {"file", code.file},
            {"num_patterns", code.patterns.num_patterns()},
            {"num_columns", code.patterns.num_columns()},
            {"values", std::vector<float>(code.patterns.values().begin(), code.patterns.values().end())},
            {"decoder", code.nn.spec().ToString()},
            {"params", std::vector<float>(code.nn.params().begin(), code.nn.params().end())},
            {"tuning_seconds", code.tuning_seconds},
            {"decoder_seconds", code.decoder_seconds},
            {"tuned_at", report::UtcDate(std::chrono::duration_cast<std::chrono::milliseconds>(
                                             std::chrono::system_clock::now().time_since_epoch())
                                             .count())},
            {"info", code.info}};
  Require(report::MakeDirectories(dir / "codes"), "codes directory");
  Require(report::WriteTextFile(CodeFile(dir, code.file), j.dump()), "write code " + code.name);
}

Code LoadCode(const std::filesystem::path& dir, const std::string& file) {
  const std::filesystem::path path = CodeFile(dir, file);
  const std::string text = Require(report::ReadTextFile(path), "--codes-from");
  const json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || j.value("format", "") != kFormat || j.value("version", 0) != 1)
    Refuse(path, std::string("not a ") + kFormat + " file of version 1");
  Code code;
  try {
    code.name = j.at("name").get<std::string>();
    code.file = j.at("file").get<std::string>();
    const int k = j.at("num_patterns").get<int>(), n = j.at("num_columns").get<int>();
    const auto values = j.at("values").get<std::vector<float>>();
    if (const core::Status s = core::PatternSet::Check(k, n); !s.ok()) Refuse(path, s.message());
    if (values.size() != static_cast<std::size_t>(k) * n) Refuse(path, "values must hold K x N numbers");
    code.patterns = core::PatternSet(k, n);
    std::copy(values.begin(), values.end(), code.patterns.values().begin());
    const auto spec = Require(core::DecoderSpec::Parse(j.at("decoder").get<std::string>()), "decoder spec");
    code.nn = Require(core::Decoder::Create(spec, k), "decoder");
    Require(code.nn.SetParams(j.at("params").get<std::vector<float>>()), "decoder params");
    code.tuning_seconds = j.at("tuning_seconds").get<double>();
    code.decoder_seconds = j.at("decoder_seconds").get<double>();
    code.info = j.at("info");
    code.info["tuned_at"] = j.value("tuned_at", std::string("at an unrecorded time"));
  } catch (const json::exception& e) {
    Refuse(path, e.what());
  }
  return code;
}

}  // namespace sltune::scanning_report
