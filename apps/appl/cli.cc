#include "cli.h"

#include <sstream>

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::cli {
namespace {

std::vector<Flag> WithCommonFlags(std::vector<Flag> flags) {
  flags.push_back({"quiet", "", "print results only: no progress bars or info lines", "", false});
  flags.push_back({"help", "", "show this help", "", false});
  return flags;
}

const Flag* FindFlag(const std::vector<Flag>& flags, const std::string& name) {
  for (const auto& f : flags)
    if (f.name == name) return &f;
  return nullptr;
}

}  // namespace

bool Args::Has(const std::string& name) const { return values_.count(name) > 0; }

std::string Args::Get(const std::string& name) const {
  auto it = values_.find(name);
  if (it != values_.end()) return it->second;
  auto d = defaults_.find(name);
  APPL_CHECK(d != defaults_.end() && !d->second.empty(), "appl ", command_, ": --", name,
             " is required (see appl ", command_, " --help)");
  return d->second;
}

std::vector<std::string> Args::GetAll(const std::string& name) const {
  auto it = repeated_.find(name);
  return it == repeated_.end() ? std::vector<std::string>{} : it->second;
}

int64_t Args::GetInt(const std::string& name) const { return ParseInt(Get(name), "--" + name); }

double Args::GetDouble(const std::string& name) const {
  return ParseDouble(Get(name), "--" + name);
}

Args Parse(const Command& cmd, const std::vector<std::string>& argv) {
  const std::vector<Flag> flags = WithCommonFlags(cmd.flags);
  Args args;
  args.command_ = cmd.name;
  for (const auto& f : flags) args.defaults_[f.name] = f.default_value;
  size_t positional = 0;
  for (size_t i = 0; i < argv.size(); ++i) {
    const std::string& tok = argv[i];
    if (tok.rfind("--", 0) != 0 && positional < cmd.positionals.size()) {
      args.values_[cmd.positionals[positional++].name] = tok;
      continue;
    }
    APPL_CHECK(tok.size() > 2 && tok.rfind("--", 0) == 0, "appl ", cmd.name,
               ": unexpected argument '", tok, "' (flags start with --; see appl ", cmd.name,
               " --help)");
    std::string name = tok.substr(2);
    std::string value;
    bool inline_value = false;
    if (auto eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      inline_value = true;
    }
    const Flag* f = FindFlag(flags, name);
    if (f == nullptr) {
      std::vector<std::string> known;
      for (const auto& k : flags) known.push_back("--" + k.name);
      throw Error(internal::Concat("appl ", cmd.name, ": unknown flag --", name, " (known: ",
                                   Join(known, ", "), ")"));
    }
    if (f->value.empty()) {
      APPL_CHECK(!inline_value, "appl ", cmd.name, ": --", name, " is a switch and takes no value");
      args.values_[name] = "1";
      continue;
    }
    if (!inline_value) {
      APPL_CHECK(i + 1 < argv.size(), "appl ", cmd.name, ": --", name, " needs a value (",
                 f->value, ")");
      value = argv[++i];
    }
    if (f->repeated) {
      args.repeated_[name].push_back(value);
      args.values_[name] = value;
      continue;
    }
    APPL_CHECK(args.values_.count(name) == 0, "appl ", cmd.name, ": --", name, " given twice");
    args.values_[name] = value;
  }
  if (!args.Has("help")) {
    if (positional < cmd.positionals.size() && !cmd.positionals[positional].optional) {
      std::string usage;
      for (const auto& p : cmd.positionals) usage += p.optional ? " [" + p.name + "]" : " " + p.name;
      throw Error(internal::Concat("appl ", cmd.name, ": missing ", cmd.positionals[positional].name,
                                   " (usage: appl ", cmd.name, usage, " [flags])"));
    }
    for (const auto& f : flags) {
      APPL_CHECK(!f.required || args.Has(f.name), "appl ", cmd.name, ": --", f.name, " ",
                 f.value, " is required (see appl ", cmd.name, " --help)");
    }
  }
  return args;
}

std::string CommandHelp(const Command& cmd) {
  std::ostringstream os;
  os << "usage: appl " << cmd.name;
  for (const auto& p : cmd.positionals) os << (p.optional ? " [" + p.name + "]" : " " + p.name);
  const std::vector<Flag> flags = WithCommonFlags(cmd.flags);
  for (const auto& f : flags) {
    if (f.required) os << " --" << f.name << " " << f.value;
  }
  os << " [flags]\n\n" << cmd.summary << "\n";
  if (!cmd.description.empty()) os << "\n" << cmd.description << "\n";
  if (!cmd.positionals.empty()) {
    os << "\narguments:\n";
    for (const auto& p : cmd.positionals) {
      std::string left = "  " + p.name;
      if (left.size() < 26) left.resize(26, ' ');
      os << left << p.help << "\n";
    }
  }
  os << "\nflags:\n";
  for (const auto& f : flags) {
    std::string left = "  --" + f.name + (f.value.empty() ? "" : " " + f.value);
    if (left.size() < 26) left.resize(26, ' ');
    else left += "  ";
    os << left << f.help;
    if (f.required) os << " (required)";
    if (!f.default_value.empty()) os << " [default: " << f.default_value << "]";
    os << "\n";
  }
  if (!cmd.examples.empty()) {
    os << "\nexamples:\n";
    for (const auto& e : cmd.examples) os << "  " << e << "\n";
  }
  return os.str();
}

std::string GlobalHelp() {
  std::ostringstream os;
  os << "appl — Agent Priors-guided Policy Learning\n\n"
        "usage: appl <command> [flags]     (appl <command> --help for its flags)\n\ncommands:\n";
  for (const auto& c : Commands()) {
    std::string left = "  " + c.name;
    left.resize(12, ' ');
    os << left << c.summary << "\n";
  }
  os << "\nErrors print one line to stderr and exit with status 1 (2 for usage errors).\n";
  return os.str();
}

std::string MarkdownReference() {
  std::ostringstream os;
  os << "# `appl` command-line reference\n\n"
        "Generated from the CLI's own flag table by `appl help --markdown`; a test keeps this "
        "file equal to that output.\n\n"
        "Every command accepts `--quiet` and `--help`. Results go to stdout, progress and "
        "diagnostics to stderr. Bad input prints one line `error: ...` naming the field, the "
        "value and the rule, and exits with status 1 (usage errors: 2); output files are "
        "written atomically, so a failed command leaves none behind.\n\n";
  for (const auto& c : Commands()) {
    os << "## `appl " << c.name << "`\n\n" << c.summary << "\n\n";
    if (!c.description.empty()) os << c.description << "\n\n";
    if (!c.positionals.empty()) {
      os << "Usage: `appl " << c.name;
      for (const auto& p : c.positionals) os << (p.optional ? " [" + p.name + "]" : " " + p.name);
      os << " [flags]`\n\n| argument | meaning |\n|---|---|\n";
      for (const auto& p : c.positionals) os << "| `" << p.name << "` | " << p.help << " |\n";
      os << "\n";
    }
    os << "| flag | value | default | meaning |\n|---|---|---|---|\n";
    for (const auto& f : c.flags) {
      os << "| `--" << f.name << "` | " << (f.value.empty() ? "(switch)" : f.value) << " | "
         << (f.required ? "required" : f.default_value.empty() ? "" : "`" + f.default_value + "`")
         << " | " << f.help << (f.repeated ? " (repeatable)" : "") << " |\n";
    }
    if (!c.examples.empty()) {
      os << "\n```sh\n";
      for (const auto& e : c.examples) os << e << "\n";
      os << "```\n";
    }
    os << "\n";
  }
  return os.str();
}

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      MakeTasksCommand(),  MakeLayoutsCommand(), MakeExpertCommand(),
      MakeDemosCommand(),  MakeReplayCommand(), MakeRenderCommand(), MakeInspectCommand(),
      MakeCasesCommand(),  MakePlannerCommand(), MakeExecCommand(),
      MakePriorCommand(),  MakeTrainCommand(),  MakePolicyCommand(), MakeRolloutCommand(), MakeBenchCommand(),
      MakeDesignCommand(),
      MakeExp1Command(),
      MakeLibraryCommand(),
      MakeComposeCommand(),
      MakeExp2Command(),
      MakeHelpCommand(),
  };
  return commands;
}

}  // namespace appl::cli
