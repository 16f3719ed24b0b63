#include "appl/library/skill_data.h"

#include <algorithm>

#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/library/segmentation.h"
#include "appl/library/segmenter.h"
#include "appl/prior/program.h"

namespace appl::library {

using nlohmann::json;

json ReadSegmentationFile(const std::filesystem::path& path) {
  try {
    return json::parse(ReadFile(path));
  } catch (const json::parse_error& e) {
    throw Error("segmentation '" + path.string() + "' is not valid JSON: " + e.what());
  }
}

int SkillIndex(const json& segmentation, const std::string& skill) {
  std::vector<std::string> names;
  const json& skills = segmentation.at("skills");
  for (size_t k = 0; k < skills.size(); ++k) {
    names.push_back(skills[k].at("name").get<std::string>());
    if (names.back() == skill) return static_cast<int>(k);
  }
  throw Error("skill '" + skill + "' is not in the segmentation of task '" +
              segmentation.value("task", std::string()) + "' (its skills: " + Join(names, ", ") + ")");
}

policy::TrainingSet SkillTrainingSet(const data::DemoReader& reader, const json& segmentation,
                                     const std::string& skill, const SkillDataOptions& options) {
  const data::DemoFileInfo& info = reader.info();
  const int k = SkillIndex(segmentation, skill);
  const json& demos = segmentation.at("demos");
  const int available = static_cast<int>(demos.size());
  const int n = options.n_demos < 0 ? available : options.n_demos;
  APPL_CHECK(n >= 1 && n <= available, "skill data: n_demos = ", options.n_demos, ": the segmentation covers ",
             available, " demonstrations; expected a count in [1, ", available, "] or -1 (all)");
  APPL_CHECK(options.context_rows >= 0 && options.context_rows < 64, "skill data: context_rows = ",
             options.context_rows, ": must lie in [0, 64)");
  policy::TrainingSet set;
  set.task = info.task;
  set.schema = info.schema;
  set.obs_dim = info.schema.dim();
  set.action_schema = *reader.task().spec().action_schema;
  set.action_dim = set.action_schema.dim();
  set.source = info.path + " (skill " + skill + ")";
  for (int i = 0; i < n; ++i) {
    const int index = demos[i].at("index").get<int>();
    const json& r = demos[i].at("ranges").at(k).at("range");
    const int start = r.at(0).get<int>(), stop = r.at(1).get<int>();
    const data::DemoEpisode e = reader.Read(index);
    APPL_CHECK(e.actions.cols == set.action_dim, "'", info.path, "': demo_", index, " has ", e.actions.cols,
               "-dim actions; the action layout has ", set.action_dim);
    APPL_CHECK(0 <= start && start < stop && stop <= e.steps(), "skill data: demo ", index, " range [", start, ", ",
               stop, ") of skill '", skill, "' does not lie in its ", e.steps(), " steps");
    const int first = std::max(0, start - options.context_rows);
    policy::Episode ep;
    ep.length = stop - first;
    ep.context = start - first;
    const size_t d = static_cast<size_t>(set.obs_dim), a = static_cast<size_t>(set.action_dim);
    ep.obs.assign(e.obs.values.begin() + static_cast<std::ptrdiff_t>(first * d),
                  e.obs.values.begin() + static_cast<std::ptrdiff_t>(stop * d));
    ep.actions.assign(e.actions.values.begin() + static_cast<std::ptrdiff_t>(first * a),
                      e.actions.values.begin() + static_cast<std::ptrdiff_t>(stop * a));
    ep.roles = SkillRoles(segmentation, k);
    set.episodes.push_back(std::move(ep));
    set.demo_indices.push_back(index);
  }
  policy::HashTrainingSet(set);
  return set;
}

json SkillRoles(const json& segmentation, int k) {
  json roles = json::object();
  const json& spec = segmentation.at("skills").at(k);
  if (spec.contains("grasped") && spec.at("grasped").is_string()) roles["grasped"] = spec.at("grasped");
  return roles;
}

std::string InstructionOfSkill(const std::string& skill_name) {
  std::string words = skill_name;
  std::replace(words.begin(), words.end(), '_', ' ');
  return words;
}

std::string SkillInstruction(const json& segmentation, int k) {
  return InstructionOfSkill(segmentation.at("skills").at(k).at("name").get<std::string>());
}

policy::TrainingSet AllSkillsTrainingSet(const data::DemoReader& reader, const json& segmentation,
                                         const SkillDataOptions& options) {
  policy::TrainingSet all;
  const json& skills = segmentation.at("skills");
  for (int k = 0; k < static_cast<int>(skills.size()); ++k) {
    policy::TrainingSet one = SkillTrainingSet(reader, segmentation, skills[k].at("name").get<std::string>(), options);
    if (k == 0) {
      all = one;
      all.episodes.clear();
      all.demo_indices.clear();
      all.source = reader.info().path + " (every skill)";
    }
    for (size_t e = 0; e < one.episodes.size(); ++e) {
      one.episodes[e].roles["instruction"] = SkillInstruction(segmentation, k);
      all.episodes.push_back(std::move(one.episodes[e]));
      all.demo_indices.push_back(one.demo_indices[e]);
    }
  }
  policy::HashTrainingSet(all);
  return all;
}

json StandInProgram(const std::string& task, const json& segmentation, int n_obs_steps) {
  json p = prior::StateHistoryProgram(task, n_obs_steps);
  json instructions = json::array();
  for (int k = 0; k < static_cast<int>(segmentation.at("skills").size()); ++k)
    instructions.push_back(SkillInstruction(segmentation, k));
  p["id"] = task + ".standin";
  p["summary"] = "language-conditioned multi-task stand-in: the state history and the instruction's words";
  p["args"] = {{"instruction",
                {{"type", "instruction"},
                 {"one_of", instructions},
                 {"train_from", "instruction"},
                 {"about", "what to do, in words: one of the skills' instructions"}}}};
  p["inputs"].push_back({{"name", "instruction"}, {"expr", "instruction"}});
  return p;
}

policy::TrainingSet LoadSkillTrainingSet(const std::filesystem::path& demos,
                                         const std::filesystem::path& segmentation_path, const std::string& skill,
                                         const SkillDataOptions& options) {
  const json seg = ReadCheckedSegmentation(demos, segmentation_path);
  data::DemoReader reader(demos);
  return SkillTrainingSet(reader, seg, skill, options);
}

json ReadCheckedSegmentation(const std::filesystem::path& demos, const std::filesystem::path& segmentation_path) {
  const json seg = ReadSegmentationFile(segmentation_path);
  RequireValidSegmentation(seg, ContextOfDemoFile(demos.string()), segmentation_path.string());
  return seg;
}

}  // namespace appl::library
