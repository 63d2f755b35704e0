// remote:HOST:PORT?OPTIONS rig specs (a client names them in CreateSession and
// GetRig). Parsed only: nothing connects. Properties: no crash; a refusal
// names the option; accepted options are in the ranges the header states.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_checks.h"
#include "remote/remote_rig.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string spec = "remote:" + std::string(reinterpret_cast<const char*>(data), size);
  auto options = sltune::devices::remote::ParseRemoteRigSpec(spec);
  if (!options.ok()) {
    sltune::fuzz::CheckMessage(options.status().message());
    return 0;
  }
  const auto& o = *options;
  const bool in_range = !o.target.empty() && o.capture_timeout_s > 0 && o.capture_timeout_s <= 3600 &&
                        o.retry_budget_s >= 0 && o.retry_budget_s <= 86400 && o.backoff_s > 0 && o.backoff_s <= 60 &&
                        o.max_backoff_s >= o.backoff_s && o.max_backoff_s <= 600 && o.connect_timeout_s > 0 &&
                        o.connect_timeout_s <= 3600 && o.rpc_timeout_s > 0 && o.rpc_timeout_s <= 3600;
  if (!in_range) sltune::fuzz::Fail("accepted options out of their ranges", spec);
  return 0;
}
