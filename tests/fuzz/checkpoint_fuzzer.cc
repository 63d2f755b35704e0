// Tuning checkpoints (c-IIIIIIII.ckpt) restored into a session. The input is
// the checkpoint's body: the harness appends the right checksum (with the
// input's first byte odd it keeps the input as it is, checksum and all), so
// the fuzzer explores the format rather than the checksum. Properties: no
// crash; a refusal says why; what a restored job checkpoints restores again
// and checkpoints to the same bytes (an older version's file is rewritten in
// the current version once, then stays).
#include <cstddef>
#include <cstdint>
#include <string>

#include "binary_io.h"
#include "fuzz/checkpoint_world.h"
#include "fuzz/fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using sltune::core::TuningJob;
  if (size == 0) return 0;
  std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if ((data[0] & 1) == 0) {
    const std::uint64_t sum = sltune::core::internal::Fnv1a64(bytes);
    bytes.append(reinterpret_cast<const char*>(&sum), sizeof sum);
  }
  auto system = sltune::fuzz::CheckpointSystem();
  auto job = TuningJob::Restore(sltune::fuzz::CheckpointSpec(), system, bytes);
  if (!job.ok()) {
    sltune::fuzz::CheckMessage(job.status().message());
    return 0;
  }
  const std::string written = (*job)->Checkpoint();
  auto again = TuningJob::Restore(sltune::fuzz::CheckpointSpec(), system, written);
  if (!again.ok()) sltune::fuzz::Fail("a restored job's checkpoint is refused", again.status().message());
  if ((*again)->Checkpoint() != written) sltune::fuzz::Fail("a checkpoint restored twice writes other bytes", "");
  return 0;
}
