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

/// The flags that choose and configure who designs in a design session (appl design,
/// appl exp1): --agent embedded|llm, --llm-model, --llm-base-url, --llm-key-file,
/// --llm-temperature, --llm-max-tokens, --llm-timeout, --llm-max-retries,
/// --llm-max-requests, --replay FILE, --resume.
std::vector<Flag> DesignerBackendFlags();
/// Reads those flags.  A flag wins over the environment (APPL_LLM_MODEL,
/// APPL_LLM_BASE_URL; the key from --llm-key-file, else APPL_LLM_API_KEY, else
/// OPENAI_API_KEY), which wins over the defaults.  --replay implies --agent llm and
/// takes the model from the transcript unless --llm-model is given.  Throws appl::Error
/// naming the flag at fault (an --llm-* flag with --agent embedded, a missing model, a
/// value out of range, an unreadable key file or replay file).
/// With replay_is_run_dir (appl exp1), --replay names the --out directory of an earlier
/// run instead of one llm.jsonl; the command resolves each session's file in it.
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
