// The CPU the bench ran on, for its JSON report (benches only).
#pragma once

#include <fstream>
#include <string>

namespace sltune::bench {

// /proc/cpuinfo's first "model name", e.g. "AMD EPYC"; "unknown" elsewhere.
inline std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

}  // namespace sltune::bench
