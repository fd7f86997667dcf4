#pragma once
/// @file
/// The `furrow-eval` command line as a library function (the executable only forwards argv),
/// so tests can run every subcommand in-process. See `usage()` for the interface; scripts depend
/// on it, keep it stable.

#include <iosfwd>
#include <string>
#include <vector>

namespace furrow::eval {

/// Exit codes of the command.
enum ExitCode : int { kExitOk = 0, kExitDataError = 1, kExitUsage = 2 };

/// The full help text.
std::string usage();

/// Run `furrow-eval <args...>` (args without the program name). Results go to `out`; errors and
/// warnings to `err`. Never throws: bad input becomes a message and a non-zero exit code.
int runCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace furrow::eval
