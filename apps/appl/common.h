// Helpers shared by the subcommands.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/agent/backend.h"
#include "appl/tasks/evaluate.h"
#include "appl/tasks/layout.h"
#include "appl/tasks/panda/cases.h"
#include "appl/tasks/task.h"
#include "cli.h"

namespace appl::cli {

/// Default of every --threads flag: "auto" (the number of hardware threads).
std::string DefaultThreads();
/// --threads: "auto" or an integer in [1, 256].
int ThreadsFlag(const Args& args);

/// The layouts of --split, filtered by --cell (comma-separated) and truncated by --limit;
/// or the single custom layout given by --layout '{"cell": "LH", "factors": [a, b]}'.
std::vector<tasks::Layout> SelectLayouts(const tasks::SingleSkillTask& task, const Args& args);

/// Prints the success report of a set of episodes: one line per group (iid, c, e) with
/// its rate and per-cell rates, the mean first-success step and warnings, then every
/// failed layout with its final metrics.
void PrintOutcomes(const tasks::SingleSkillTask& task, const std::vector<tasks::LayoutOutcome>& outcomes);

/// Where the flags of an agent backend are used: who the agent is, whether --agent chooses
/// it, and what --replay names.
struct AgentBackendUse {
  std::string who = "who designs";       ///< the --agent flag's help starts with this
  bool agent_flag = true;                ///< false: no --agent flag; `agent` is the backend
  std::string agent = "embedded";        ///< with agent_flag false: "embedded" or "llm"
  std::string llm_condition = "with --agent llm";  ///< when the --llm-* flags apply, for errors
  std::string no_model_note = "the embedded designer asks no model";  ///< why they do not apply otherwise
  std::string unit = "session";          ///< what one transcript records
  bool replay_is_run_dir = false;        ///< --replay names the --out directory of an earlier run
};

/// The flags that choose and configure an agent backend: --agent embedded|llm (when
/// use.agent_flag), --llm-model, --llm-base-url, --llm-key-file, --llm-temperature,
/// --llm-max-tokens, --llm-timeout, --llm-max-retries, --llm-max-requests, --llm-price,
/// --replay FILE|DIR, --resume.
std::vector<Flag> AgentBackendFlags(const AgentBackendUse& use);
/// Reads those flags.  A flag wins over the environment (APPL_LLM_MODEL,
/// APPL_LLM_BASE_URL; the key from --llm-key-file, else APPL_LLM_API_KEY, else
/// OPENAI_API_KEY), which wins over the defaults.  --replay implies --agent llm and
/// takes the model from the transcript unless --llm-model is given.  Throws appl::Error
/// naming the flag at fault (an --llm-* flag without the llm backend, a missing model, a
/// value out of range, an unreadable key file or replay file).
/// With use.replay_is_run_dir, --replay names the --out directory of an earlier run
/// instead of one llm.jsonl; the command resolves each transcript in it.
agent::DesignerBackendOptions AgentBackendFromArgs(const Args& args, const AgentBackendUse& use);

/// The design sessions' backend flags (appl design, appl exp1): AgentBackendFlags with
/// the defaults of AgentBackendUse, and their reader.
std::vector<Flag> DesignerBackendFlags();
agent::DesignerBackendOptions DesignerBackendFromArgs(const Args& args, bool replay_is_run_dir = false);

/// Pads `s` to `width` characters (left-aligned).
std::string Pad(std::string s, size_t width);

/// The case named `id` among the task's cases, or a user's case file when `cases_file`
/// is not empty; throws appl::Error listing the ids there are.
tasks::panda::CaseSpec FindCase(const tasks::panda::LongHorizonTask& task, const std::string& id,
                                const std::string& cases_file);

/// --suite: motion, task, composition or all; throws appl::Error naming the value.
void CheckSuiteFlag(const std::string& suite);

/// The cases named by `ids` (in that order), then every case of `suite` (motion, task,
/// composition or all; "" for none), from the task's cases or a user's case file, read
/// once.  Throws appl::Error for an unknown id (as FindCase) or suite.
std::vector<tasks::panda::CaseSpec> SelectCases(const tasks::panda::LongHorizonTask& task,
                                                const std::vector<std::string>& ids, const std::string& suite,
                                                const std::string& cases_file);

/// The JSON document in the file `path` given by --`flag`; throws appl::Error naming the
/// flag and the file when it is missing or not JSON.
nlohmann::json ReadJsonFile(const std::string& flag, const std::string& path);

}  // namespace appl::cli
