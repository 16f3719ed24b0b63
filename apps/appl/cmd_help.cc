// appl help — the command list, one command's help, or the Markdown reference.
#include <cstdio>

#include "appl/core/error.h"
#include "cli.h"

namespace appl::cli {
namespace {

int Run(const Args& args) {
  if (args.Has("markdown")) {
    std::fputs(MarkdownReference().c_str(), stdout);
    return 0;
  }
  if (args.Has("command")) {
    const std::string name = args.Get("command");
    for (const auto& c : Commands()) {
      if (c.name == name) {
        std::fputs(CommandHelp(c).c_str(), stdout);
        return 0;
      }
    }
    throw Error("help: unknown command '" + name + "'");
  }
  std::fputs(GlobalHelp().c_str(), stdout);
  return 0;
}

}  // namespace

Command MakeHelpCommand() {
  Command c;
  c.name = "help";
  c.summary = "show help, or the Markdown CLI reference (docs/cli.md)";
  c.flags = {{"command", "NAME", "show the help of this command", "", false},
             {"markdown", "", "print the full reference as Markdown", "", false}};
  c.run = Run;
  return c;
}

}  // namespace appl::cli
