// appl — the APPL command-line interface.  One file per subcommand (cmd_*.cc); this file
// only dispatches and is the catch-all that turns any error into one line and a non-zero
// exit status.
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "appl/core/error.h"
#include "appl/core/log.h"
#include "cli.h"

namespace {

constexpr int kExitError = 1;
constexpr int kExitUsage = 2;

int Dispatch(int argc, char** argv) {
  using namespace appl::cli;
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::fputs(GlobalHelp().c_str(), argc < 2 ? stderr : stdout);
    return argc < 2 ? kExitUsage : 0;
  }
  const std::string name = argv[1];
  const Command* cmd = nullptr;
  for (const auto& c : Commands())
    if (c.name == name) cmd = &c;
  if (cmd == nullptr) {
    std::fprintf(stderr, "error: unknown command '%s' (run appl --help for the list)\n",
                 name.c_str());
    return kExitUsage;
  }
  Args args;
  try {
    args = Parse(*cmd, std::vector<std::string>(argv + 2, argv + argc));
  } catch (const appl::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return kExitUsage;
  }
  if (args.Has("help")) {
    std::fputs(CommandHelp(*cmd).c_str(), stdout);
    return 0;
  }
  if (args.Has("quiet")) appl::SetLogLevel(appl::LogLevel::kWarn);
  return cmd->run(args);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Dispatch(argc, argv);
  } catch (const appl::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
  } catch (const appl::InternalError& e) {
    std::fprintf(stderr, "error: %s (please report this)\n", e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
  }
  return kExitError;
}
