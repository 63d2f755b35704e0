// Facts about the machine a measurement ran on, for the reports to state.
#pragma once

#include <string>

namespace sltune::report {

// /proc/cpuinfo's first "model name", e.g. "AMD EPYC 7763 64-Core Processor";
// "unknown" where there is none.
std::string CpuModel();
// The CPU model in a cpuinfo text ("unknown" when it names none).
std::string CpuModelOf(const std::string& cpuinfo);
// Hardware threads (std::thread::hardware_concurrency; 0 when unknown).
unsigned CoreCount();
// The cores this process may run on, as `nproc` counts them (its CPU affinity;
// the online CPUs where that is unknown): a shared machine or a container can
// give fewer than CoreCount().
int UsableCores();

}  // namespace sltune::report
