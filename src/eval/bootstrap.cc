// Paired stratified bootstrap (see bootstrap.h).
#include "appl/eval/bootstrap.h"

#include <algorithm>
#include <cmath>

#include "appl/core/error.h"
#include "appl/core/rng.h"
#include "appl/tasks/layout.h"

namespace appl::eval {

double Quantile(std::vector<double> values, double q) {
  APPL_CHECK(!values.empty(), "quantile of an empty list");
  APPL_CHECK(q >= 0 && q <= 1, "quantile q = ", q, ": expected a value in [0, 1]");
  std::sort(values.begin(), values.end());
  const double pos = q * static_cast<double>(values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, values.size() - 1);
  const double f = pos - static_cast<double>(lo);
  return values[lo] + f * (values[hi] - values[lo]);
}

const GroupRates& RatesView::At(const std::string& task, const std::string& series) const {
  const size_t t = owner_->TaskIndex(task), s = owner_->SeriesIndex(series);
  return rates_[t * owner_->series_names_.size() + s];
}

size_t Bootstrap::TaskIndex(const std::string& task) const {
  for (size_t i = 0; i < task_names_.size(); ++i)
    if (task_names_[i] == task) return i;
  throw Error("bootstrap: unknown task '" + task + "'");
}

size_t Bootstrap::SeriesIndex(const std::string& series) const {
  for (size_t i = 0; i < series_names_.size(); ++i)
    if (series_names_[i] == series) return i;
  throw Error("bootstrap: unknown series '" + series + "'");
}

RatesView Bootstrap::View(int sample) const {
  RatesView v;
  v.owner_ = this;
  const size_t per = task_names_.size() * series_names_.size();
  v.rates_ = sample < 0 ? original_.data() : resampled_.data() + static_cast<size_t>(sample) * per;
  return v;
}

namespace {

// One task prepared for resampling: its strata and the outcome matrix.
struct Strata {
  std::vector<std::vector<int>> states;  ///< per cell present: the state indices
  std::vector<tasks::Group> group;       ///< per cell present
};

// Group rates of every series from per-state weights (how often each state was drawn).
void Rates(const Strata& strata, const std::vector<const std::vector<uint8_t>*>& outcomes,
           const std::vector<int>& weight, GroupRates* out) {
  for (size_t s = 0; s < outcomes.size(); ++s) {
    double sum[3] = {0, 0, 0};
    int cells[3] = {0, 0, 0};
    for (size_t c = 0; c < strata.states.size(); ++c) {
      int hits = 0, drawn = 0;
      for (int i : strata.states[c]) {
        hits += weight[i] * (*outcomes[s])[i];
        drawn += weight[i];
      }
      const int g = static_cast<int>(strata.group[c]);
      sum[g] += static_cast<double>(hits) / drawn;
      ++cells[g];
    }
    out[s].iid = sum[0] / cells[0];
    out[s].c = sum[1] / cells[1];
    out[s].e = sum[2] / cells[2];
  }
}

}  // namespace

Bootstrap::Bootstrap(std::vector<BootstrapTask> tasks, BootstrapOptions options) : options_(options) {
  APPL_CHECK(options_.resamples >= 1, "bootstrap: resamples = ", options_.resamples, " must be >= 1");
  APPL_CHECK(options_.level > 0 && options_.level < 1, "bootstrap: level = ", options_.level,
             " must lie in (0, 1)");
  APPL_CHECK(!tasks.empty(), "bootstrap: no tasks");
  for (const auto& [name, _] : tasks.front().series) series_names_.push_back(name);
  APPL_CHECK(!series_names_.empty(), "bootstrap: task '", tasks.front().task, "' has no series");

  std::vector<Strata> strata(tasks.size());
  for (size_t t = 0; t < tasks.size(); ++t) {
    const BootstrapTask& bt = tasks[t];
    task_names_.push_back(bt.task);
    APPL_CHECK(!bt.cells.empty(), "bootstrap: task '", bt.task, "' has no states");
    std::map<std::string, size_t> slot;
    for (size_t i = 0; i < bt.cells.size(); ++i) {
      const tasks::Cell cell = tasks::ParseCell(bt.cells[i]);  // throws for an unknown name
      auto [it, fresh] = slot.emplace(bt.cells[i], strata[t].states.size());
      if (fresh) {
        strata[t].states.emplace_back();
        strata[t].group.push_back(tasks::GroupOf(cell));
      }
      strata[t].states[it->second].push_back(static_cast<int>(i));
    }
    for (tasks::Group g : {tasks::Group::kIid, tasks::Group::kC, tasks::Group::kE})
      APPL_CHECK(std::count(strata[t].group.begin(), strata[t].group.end(), g) > 0, "bootstrap: task '", bt.task,
                 "' has no state in group '", tasks::GroupName(g), "'");
    std::vector<std::string> names;
    for (const auto& [name, outcomes] : bt.series) {
      names.push_back(name);
      APPL_CHECK(outcomes.size() == bt.cells.size(), "bootstrap: task '", bt.task, "', series '", name, "': ",
                 outcomes.size(), " outcomes for ", bt.cells.size(), " states");
    }
    APPL_CHECK(names == series_names_, "bootstrap: task '", bt.task,
               "' lists other series than task '", tasks.front().task, "'");
  }

  const size_t nt = tasks.size(), ns = series_names_.size();
  original_.resize(nt * ns);
  resampled_.resize(static_cast<size_t>(options_.resamples) * nt * ns);
  for (size_t t = 0; t < nt; ++t) {
    std::vector<const std::vector<uint8_t>*> outcomes;
    for (const auto& name : series_names_) outcomes.push_back(&tasks[t].series.at(name));
    std::vector<int> weight(tasks[t].cells.size(), 1);
    Rates(strata[t], outcomes, weight, &original_[t * ns]);
    // The stream of task t: its draws never depend on the series (pairing) and not on
    // the other tasks either (adding a task leaves the others' resamples unchanged).
    Rng rng(DeriveSeed("exp1-bootstrap/" + tasks[t].task, options_.seed));
    for (int r = 0; r < options_.resamples; ++r) {
      std::fill(weight.begin(), weight.end(), 0);
      for (const auto& cell_states : strata[t].states)
        for (size_t k = 0; k < cell_states.size(); ++k)
          ++weight[cell_states[rng.UniformInt(cell_states.size())]];
      Rates(strata[t], outcomes, weight, &resampled_[(static_cast<size_t>(r) * nt + t) * ns]);
    }
  }
}

const GroupRates& Bootstrap::Original(const std::string& task, const std::string& series) const {
  return View(-1).At(task, series);
}

double Bootstrap::Estimate(const Statistic& statistic) const { return statistic(View(-1)); }

Interval Bootstrap::Summarize(const Statistic& statistic) const {
  Interval out;
  out.estimate = statistic(View(-1));
  std::vector<double> values(options_.resamples);
  for (int r = 0; r < options_.resamples; ++r) values[r] = statistic(View(r));
  const double alpha = 1 - options_.level;
  out.lo = Quantile(values, alpha / 2);
  out.hi = Quantile(std::move(values), 1 - alpha / 2);
  return out;
}

}  // namespace appl::eval
