// Writes the checkpoint harness's seed corpus: checkpoints of its world at
// iterations 0, 1, 2 and 5, as bodies with a leading even byte (the harness
// appends the checksum; see checkpoint_fuzzer.cc).
//   make_checkpoint_seeds DIR
#include <cstdio>
#include <fstream>
#include <string>

#include "fuzz/checkpoint_world.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_checkpoint_seeds DIR\n");
    return 2;
  }
  auto system = sltune::fuzz::CheckpointSystem();
  auto job = sltune::core::TuningJob::Create(sltune::fuzz::CheckpointSpec(), system);
  if (!job.ok()) {
    std::fprintf(stderr, "%s\n", job.status().message().c_str());
    return 1;
  }
  for (int iteration = 0; iteration <= 5; ++iteration) {
    if (iteration == 0 || iteration == 1 || iteration == 2 || iteration == 5) {
      const std::string bytes = (*job)->Checkpoint();
      const std::string path = std::string(argv[1]) + "/iteration-" + std::to_string(iteration);
      std::ofstream out(path, std::ios::binary);
      out.put('\0');
      out.write(bytes.data(), static_cast<std::streamsize>(bytes.size() - 8));  // without the checksum
      if (!out) {
        std::fprintf(stderr, "cannot write %s\n", path.c_str());
        return 1;
      }
    }
    if (auto step = (*job)->RunIterations(1); !step.ok()) {
      std::fprintf(stderr, "%s\n", step.message().c_str());
      return 1;
    }
  }
  return 0;
}
