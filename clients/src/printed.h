// printf-style text and times for the client library: sltune::report's
// (sltune/report/numbers.h), the one number- and time-formatting helper of
// the CLI and the reports.
#pragma once

#include "sltune/report/numbers.h"

namespace sltune::client {

using report::Printed;
using report::PrintedTime;

}  // namespace sltune::client
