// The flag table and command registry of the `appl` CLI.  Each subcommand lives in its
// own cmd_<name>.cc and describes its flags here; the same table produces `--help`,
// `appl help --markdown` (docs/cli.md) and the parser's error messages.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

namespace appl::cli {

/// One flag of a command.
struct Flag {
  std::string name;           ///< without dashes, e.g. "task"
  std::string value;          ///< value placeholder, e.g. "NAME"; empty for a switch
  std::string help;           ///< one sentence
  std::string default_value;  ///< shown in help; empty means none
  bool required = false;
  bool repeated = false;      ///< may be given several times (Args::GetAll)
};

/// A positional argument (given in order, before or between flags).
struct Positional {
  std::string name;  ///< e.g. "DIR"
  std::string help;
  bool optional = false;  ///< may be left out (only after the required ones)
};

/// Parsed flag values of one invocation.
class Args {
 public:
  bool Has(const std::string& name) const;
  /// The value (or default); throws appl::Error when a required flag is missing.
  std::string Get(const std::string& name) const;
  int64_t GetInt(const std::string& name) const;
  double GetDouble(const std::string& name) const;
  bool GetSwitch(const std::string& name) const { return Has(name); }
  /// Every value of a repeated flag, in order (empty when not given).
  std::vector<std::string> GetAll(const std::string& name) const;

 private:
  friend Args Parse(const struct Command& cmd, const std::vector<std::string>& argv);
  std::string command_;
  std::map<std::string, std::string> values_;
  std::map<std::string, std::string> defaults_;
  std::map<std::string, std::vector<std::string>> repeated_;
};

/// One subcommand.
struct Command {
  std::string name;
  std::string summary;      ///< one line for the command list
  std::string description;  ///< a paragraph for `appl <name> --help`
  std::vector<std::string> examples;
  std::vector<Positional> positionals;  ///< in this order; optional ones last
  std::vector<Flag> flags;
  std::function<int(const Args&)> run;
};

/// Parses `--name value`, `--name=value` and switches; throws appl::Error naming an
/// unknown flag (with the known ones), a missing value or a missing required flag.
Args Parse(const Command& cmd, const std::vector<std::string>& argv);

/// Help text of one command / of the whole CLI.
std::string CommandHelp(const Command& cmd);
std::string GlobalHelp();
/// docs/cli.md, generated from the command table.
std::string MarkdownReference();

/// All subcommands, in help order.
const std::vector<Command>& Commands();

// One factory per subcommand (cmd_<name>.cc).
Command MakeTasksCommand();
Command MakeLayoutsCommand();
Command MakeExpertCommand();
Command MakeDemosCommand();
Command MakeReplayCommand();
Command MakeRenderCommand();
Command MakeInspectCommand();
Command MakePriorCommand();
Command MakeTrainCommand();
Command MakePolicyCommand();
Command MakeRolloutCommand();
Command MakeBenchCommand();
Command MakeDesignCommand();
Command MakeExp1Command();
Command MakeLibraryCommand();
Command MakeCasesCommand();
Command MakePlannerCommand();
Command MakeExecCommand();
Command MakeComposeCommand();
Command MakeExp2Command();
Command MakeHelpCommand();

}  // namespace appl::cli
