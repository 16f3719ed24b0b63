#include "appl/runtime/composer.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl::runtime {

using nlohmann::json;

void ComposerOptions::Validate() const {
  APPL_CHECK(retries >= 0, "composer: retries = ", retries, ": must be >= 0");
  APPL_CHECK(max_calls_per_skill >= 1, "composer: max_calls_per_skill = ", max_calls_per_skill, ": must be >= 1");
  APPL_CHECK(std::isfinite(duration_factor) && duration_factor > 0, "composer: duration_factor = ", duration_factor,
             ": must be finite and > 0");
}

namespace {

using Names = std::vector<std::string>;

bool Has(const Names& v, const std::string& x) { return std::find(v.begin(), v.end(), x) != v.end(); }

std::string List(const Names& v) { return v.empty() ? std::string("(none)") : "{" + Join(v, ", ") + "}"; }

// A skill as the catalogue tool describes it, its policies best verification first (ties:
// catalogue order), with the composer's bookkeeping.
struct SkillView : CatalogueSkill {
  explicit SkillView(CatalogueSkill s) : CatalogueSkill(std::move(s)) {
    std::stable_sort(policies.begin(), policies.end(),
                     [](const CataloguePolicy& a, const CataloguePolicy& b) { return a.pass_rate() > b.pass_rate(); });
    dropped = policies.empty();
  }
  size_t current = 0;  // the policy in use
  int failures = 0;    // failed calls of the current policy in a row
  int calls = 0;
  bool dropped = false;
};

Names NamesOf(const json& j) { return j.get<Names>(); }

struct Choice {
  int skill = -1;
  Names aims;       // the predicates the call is for
  std::string why;  // the reasoning, for the notebook
};

class Planner {
 public:
  Planner(std::vector<SkillView>& skills, const Names& goal) : skills_(skills), goal_(goal) {}

  void SetPredicates(const json& predicates) {
    holds_.clear();
    for (const auto& [name, value] : predicates.items()) holds_[name] = value.get<bool>();
  }
  bool Holds(const std::string& p) const {
    auto it = holds_.find(p);
    return it != holds_.end() && it->second;
  }
  Names Unmet(const Names& preds) const {
    Names out;
    for (const auto& p : preds)
      if (!Holds(p)) out.push_back(p);
    return out;
  }

  // Rules 1 and 2, with the fallback when no skill's criterion names a target.
  Choice Choose(const Names& targets) {
    std::vector<int> chain;
    Choice c = Resolve(targets, chain);
    if (c.skill >= 0) return c;
    // No usable skill achieves a target: try one that passes through new states (the
    // executor stops at the goal's first attainment), in demonstrated order.
    std::vector<int> cands;
    for (const auto& s : skills_)
      if (Usable(s, chain) && !Unmet(s.criterion).empty() && !UndoesHeldGoal(s)) cands.push_back(s.order);
    c = Pick(cands, chain, [&](const SkillView& s) { return Unmet(s.criterion); });
    if (c.skill >= 0)
      c.why = "no usable skill's exit criterion names " + List(targets) + "; trying " + skills_[c.skill].name +
              ", whose course may pass through them. " + c.why;
    return c;
  }

 private:
  bool Usable(const SkillView& s, const std::vector<int>& chain) const {
    return !s.dropped && std::find(chain.begin(), chain.end(), s.order) == chain.end();
  }
  bool UndoesHeldGoal(const SkillView& s) const {
    for (const auto& p : s.Undoes())
      if (Has(goal_, p) && Holds(p)) return true;
    return false;
  }
  static int Count(const Names& of, const Names& in) {
    int n = 0;
    for (const auto& p : of) n += Has(in, p) ? 1 : 0;
    return n;
  }

  // Skills achieving the targets: not undoing a held goal predicate first, then most
  // targets, then demonstrated order.
  Choice Resolve(const Names& targets, std::vector<int>& chain) {
    std::vector<int> cands;
    for (const auto& s : skills_)
      if (Usable(s, chain) && Count(s.criterion, targets) > 0) cands.push_back(s.order);
    std::stable_sort(cands.begin(), cands.end(), [&](int a, int b) {
      const SkillView &x = skills_[a], &y = skills_[b];
      if (UndoesHeldGoal(x) != UndoesHeldGoal(y)) return !UndoesHeldGoal(x);
      return Count(x.criterion, targets) > Count(y.criterion, targets);
    });
    return Pick(cands, chain, [&](const SkillView& s) {
      Names aims;
      for (const auto& p : s.criterion)
        if (Has(targets, p)) aims.push_back(p);
      return aims;
    });
  }

  // The first candidate whose prerequisites hold, or the skill that resolves them; else
  // the first candidate as it is.
  template <typename Aims>
  Choice Pick(const std::vector<int>& cands, std::vector<int>& chain, Aims aims_of) {
    for (int k : cands) {
      const SkillView& s = skills_[k];
      Names prereq;
      for (const auto& p : s.entry)
        if (!Holds(p) && Achievable(p, s, chain)) prereq.push_back(p);
      if (prereq.empty()) {
        const Names unmet = Unmet(s.entry);
        return {k, aims_of(s),
                s.name + " achieves " + List(aims_of(s)) +
                    (unmet.empty() ? " and its entry holds"
                                   : "; its missing entry " + List(unmet) + " is no usable skill's to bring about")};
      }
      chain.push_back(k);
      Choice sub = Resolve(prereq, chain);
      chain.pop_back();
      if (sub.skill >= 0) {
        sub.why += "; it is a prerequisite of " + s.name + " (entry " + List(prereq) + " missing)";
        return sub;
      }
    }
    if (cands.empty()) return {};
    const SkillView& s = skills_[cands.front()];
    return {s.order, aims_of(s), s.name + " achieves " + List(aims_of(s)) + "; its missing entry " +
                                     List(Unmet(s.entry)) + " cannot be brought about, trying it anyway"};
  }

  // Some other usable skill achieves `p` without undoing a goal predicate that holds.
  bool Achievable(const std::string& p, const SkillView& for_skill, const std::vector<int>& chain) const {
    for (const auto& s : skills_)
      if (s.order != for_skill.order && Usable(s, chain) && Has(s.criterion, p) && !UndoesHeldGoal(s)) return true;
    return false;
  }

  std::vector<SkillView>& skills_;
  const Names& goal_;
  std::map<std::string, bool> holds_;
};

// Rule 4's applicability step: reads the contracts of the skill's remaining policies and,
// when any reports an applicability check, puts the verified ones (pass rate > 0) whose
// check admits the current state first, each group by verification.  Returns the note
// ("" when no contract reports a check, or the request budget is short).
std::string RankByApplicability(RuntimeSession& session, SkillView& s) {
  const size_t n = s.policies.size() - s.current;
  if (n < 2 || session.requests_left() < static_cast<int>(n) + 3) return "";
  std::map<std::string, int> admitted;  // policy -> 1 inside, 0 outside (absent: no check)
  std::string seen;
  for (size_t i = s.current; i < s.policies.size(); ++i) {
    const agent::ToolResult c = session.Request("read_contract", {{"policy", s.policies[i].name}});
    if (!c.ok || !c.value.contains("applicability") || !c.value.at("applicability").is_object() ||
        !c.value.at("applicability").contains("inside"))
      continue;
    const json& a = c.value.at("applicability");
    const bool inside = a.at("inside").get<bool>();
    admitted[s.policies[i].name] = inside ? 1 : 0;
    seen += (seen.empty() ? "" : ", ") + s.policies[i].name + (inside ? " inside" : " outside");
    if (!inside && a.contains("worst_name")) seen += " (worst " + a.at("worst_name").get<std::string>() + ")";
  }
  if (admitted.empty()) return "";
  auto first = [&](const CataloguePolicy& p) {
    auto it = admitted.find(p.name);
    return it != admitted.end() && it->second == 1 && p.pass_rate() > 0;
  };
  std::stable_sort(s.policies.begin() + static_cast<std::ptrdiff_t>(s.current), s.policies.end(),
                   [&](const CataloguePolicy& a, const CataloguePolicy& b) {
                     if (first(a) != first(b)) return first(a);
                     return a.pass_rate() > b.pass_rate();
                   });
  return "applicability now: " + seen;
}

json StopGroup(const Names& preds) {
  json g = json::array();
  for (const auto& p : preds) g.push_back({{"metric", p}, {"op", "=="}, {"value", 1}});
  return g;
}

// Ends the session with `reason` and completes the result from the executor.
ComposerResult Finish(RuntimeSession& session, ComposerResult& result, const std::string& reason) {
  result.finish_reason = reason;
  session.Request("finish", {{"reason", reason}});
  result.goal_reached = session.executor().goal_reached();
  result.episode_steps = session.executor().steps();
  return result;
}

// Every composer's opening requests: the catalogue (read back) and the episode now.
// Returns why the session must finish at once, or "".
std::string Open(RuntimeSession& session, Catalogue& catalogue, json& episode) {
  const agent::ToolResult cat = session.Request("catalogue", json::object());
  const agent::ToolResult obs = session.Request("observe", {{"observation", false}});
  if (!cat.ok || !obs.ok) return "could not read the catalogue or the episode";
  try {
    catalogue = Catalogue::FromJson(cat.value);
  } catch (const Error& e) {
    return std::string("the catalogue's answer does not read: ") + e.what();
  }
  episode = obs.value;
  return "";
}

}  // namespace

ComposerResult Compose(RuntimeSession& session, const ComposerOptions& options) {
  options.Validate();
  ComposerResult result;
  if (session.finished()) return result;
  auto finish = [&](const std::string& reason) { return Finish(session, result, reason); };
  Catalogue catalogue;
  json episode;
  if (const std::string why = Open(session, catalogue, episode); !why.empty()) return finish(why);
  std::vector<SkillView> skills;  // indexed by order (Catalogue::Validate holds it to the index)
  for (auto& s : catalogue.skills) {
    if (s.order != static_cast<int>(skills.size())) return finish("the catalogue's skills are not in demonstrated order");
    skills.emplace_back(std::move(s));
  }
  const Names goal = NamesOf(episode.at("goal"));
  Planner planner(skills, goal);
  planner.SetPredicates(episode.at("predicates"));
  bool goal_holds = episode.at("goal_holds");
  bool episode_over = episode.at("finished");

  std::set<std::string> held;  // goal predicates that have held
  std::set<std::string> lost;  // held, then lost (reported once until restored)
  std::string last;            // what the previous call did
  auto note_held = [&] {
    for (const auto& p : goal)
      if (planner.Holds(p)) {
        held.insert(p);
        lost.erase(p);
      }
  };
  note_held();

  while (!goal_holds && !episode_over) {
    if (session.requests_left() < 3) return finish("request budget spent (" + std::to_string(session.requests()) + " used)");
    std::string regress;
    for (const auto& p : goal)
      if (held.count(p) && !planner.Holds(p) && lost.insert(p).second) {
        ++result.regressions;
        regress += (regress.empty() ? "" : ", ") + p;
      }
    const Names targets = planner.Unmet(goal);
    Choice choice = planner.Choose(targets);
    if (choice.skill < 0)  // rule 8: a skill the catalogue gives no exit criterion, once, in order
      for (const SkillView& u : skills)
        if (!u.dropped && u.criterion.empty()) {
          choice = {u.order, {}, u.name + "'s exit criterion is unknown (the catalogue gives none), so nothing can be "
                                          "planned for it: calling it once, in catalogue order, for the longest call"};
          break;
        }
    if (choice.skill < 0) return finish("nothing left to try for " + List(targets) + "; " + last);

    SkillView& s = skills[choice.skill];
    const std::string applicability = s.failures == 0 ? RankByApplicability(session, s) : "";
    const CataloguePolicy& p = s.policies[s.current];
    const int duration =
        s.max_steps > 0 ? std::min(exec::kMaxCallSteps, static_cast<int>(std::ceil(options.duration_factor * s.max_steps)))
                        : exec::kMaxCallSteps;
    json stop = json::array();
    if (!s.criterion.empty()) stop.push_back(StopGroup(s.criterion));
    if (!choice.aims.empty() && choice.aims != s.criterion) stop.push_back(StopGroup(choice.aims));
    const json call = {{"policy", p.name}, {"args", json::object()}, {"duration", duration}, {"stop_when", stop}};

    std::string note = "call " + std::to_string(result.calls + 1) + ": ";
    if (!last.empty()) note += "after " + last + "; ";
    if (!regress.empty()) note += "regression: " + regress + " held and was lost; ";
    note += "goal " + List(targets) + " unmet; " + choice.why + "; " +
            (applicability.empty() ? "" : applicability + "; ") + "policy " + p.name + " (verified " +
            std::to_string(p.passed) + "/" + std::to_string(p.runs) +
            (s.failures > 0 ? ", retry " + std::to_string(s.failures) : "") + "), duration " +
            std::to_string(duration) +
            (stop.empty() ? ", no stop condition"
                          : ", stop when " + List(s.criterion) +
                                (!choice.aims.empty() && choice.aims != s.criterion ? " or " + List(choice.aims) : "") +
                                " hold");
    session.Request("notebook", {{"append", note.substr(0, session.options().max_note_chars)}});

    const agent::ToolResult out = session.Request("call_policy", call);
    ++result.calls;
    ++s.calls;
    result.called.push_back(p.name);
    bool achieved = false;
    if (!out.ok) {
      if (out.error.rule == "episode-finished") return finish("the episode is over (" + out.error.message + ")");
      last = p.name + " was refused (" + out.error.rule + ": " + out.error.message + ")";
      s.failures = options.retries + 1;  // a refused policy is not retried
    } else {
      const json& state = out.value.at("state");
      planner.SetPredicates(state.at("predicates"));
      goal_holds = out.value.at("goal_holds");
      episode_over = state.at("finished");
      achieved = goal_holds || planner.Unmet(choice.aims).empty();
      last = p.name + " (" + out.value.at("stop_reason").get<std::string>() + ", " +
             std::to_string(out.value.at("steps").get<int>()) + " steps) " +
             (achieved ? "achieved " + List(choice.aims) : "left " + List(planner.Unmet(choice.aims)) + " unmet");
      s.failures = achieved ? 0 : s.failures + 1;
      if (s.criterion.empty() && !s.dropped) {
        s.dropped = true;
        last += "; " + s.name + "'s outcome cannot be judged without its criterion, so it is not called again";
      }
    }
    if (s.failures > options.retries) {
      s.failures = 0;
      if (++s.current >= s.policies.size()) {
        s.dropped = true;
        last += "; " + s.name + " has no policy left";
      } else {
        ++result.switches;
        last += "; switching to " + s.policies[s.current].name;
      }
    }
    if (s.calls >= options.max_calls_per_skill && !s.dropped) {
      s.dropped = true;
      last += "; " + s.name + " was called " + std::to_string(s.calls) + " times and is set aside";
    }
    note_held();
  }
  return finish(goal_holds ? "the goal holds" : "the episode is over (step cap)");
}

void FixedOrderOptions::Validate() const {
  APPL_CHECK(failures_per_policy >= 1, "fixed order: failures_per_policy = ", failures_per_policy, ": must be >= 1");
  APPL_CHECK(duration >= 1 && duration <= exec::kMaxCallSteps, "fixed order: duration = ", duration,
             ": must lie in [1, ", exec::kMaxCallSteps, "]");
}

ComposerResult ComposeFixedOrder(RuntimeSession& session, const FixedOrderOptions& options) {
  options.Validate();
  ComposerResult result;
  if (session.finished()) return result;
  auto finish = [&](const std::string& reason) { return Finish(session, result, reason); };
  Catalogue catalogue;
  json episode;
  if (const std::string why = Open(session, catalogue, episode); !why.empty()) return finish(why);
  if (episode.at("goal_holds")) return finish("the goal holds");
  // One skill: its policies in turn until its criterion holds.  Returns a finish reason
  // when the session must end, "" to go on with the next skill.
  auto run_skill = [&](const SkillView& s) -> std::string {
    for (size_t k = 0; k < s.policies.size(); ++k) {
      if (k > 0) ++result.switches;
      for (int failed = 0; failed < options.failures_per_policy;) {
        if (session.requests_left() < 2) return "request budget spent (" + std::to_string(session.requests()) + " used)";
        json stop = json::array();
        if (!s.criterion.empty()) stop.push_back(StopGroup(s.criterion));
        const agent::ToolResult out =
            session.Request("call_policy", {{"policy", s.policies[k].name},
                                            {"args", json::object()},
                                            {"duration", options.duration},
                                            {"stop_when", stop}});
        ++result.calls;
        result.called.push_back(s.policies[k].name);
        if (!out.ok) {
          if (out.error.rule == "episode-finished") return "the episode is over (" + out.error.message + ")";
          break;  // a refused policy: the skill's next one
        }
        if (out.value.at("goal_holds")) return "the goal holds";
        const json& state = out.value.at("state");
        if (state.at("finished")) return "the episode is over (step cap)";
        bool done = true;
        for (const auto& c : s.criterion) done = done && state.at("predicates").value(c, false);
        if (done) return "";
        ++failed;
      }
    }
    return "";
  };
  for (const CatalogueSkill& raw : catalogue.skills) {
    const std::string reason = run_skill(SkillView(raw));  // policies best verification first
    if (!reason.empty()) return finish(reason);
  }
  return finish("every skill was called in demonstrated order");
}

}  // namespace appl::runtime
