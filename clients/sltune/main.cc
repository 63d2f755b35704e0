// sltune: the command-line client of sltuned (docs/cli.md).
#include "sltune/client/cli.h"

int main(int argc, char** argv) {
  sltune::client::InstallTerminationHandler();
  return sltune::client::RunCli(argc, argv);
}
