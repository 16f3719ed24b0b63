// The Exp. 1 report (see exp1_report.h).
#include "appl/eval/exp1_report.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "appl/agent/json_read.h"
#include "appl/agent/options.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "appl/core/strings.h"
#include "appl/eval/bootstrap.h"
#include "appl/eval/exp1.h"

namespace appl::eval {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kResultsFormat = "appl-exp1-results";

std::string Pct(double x) { return FormatFixed(100.0 * x, 2); }
std::string SeriesId(const std::string& system, int n) { return system + "@" + std::to_string(n); }

const char* SystemLabel(const std::string& s) {
  if (s == "B0") return "Diffusion Policy (B0)";
  if (s == "B1") return "Relational prior (B1)";
  if (s == "q1") return "APPL, first proposal (q1)";
  if (s == "q3") return "APPL, best of three (q3)";
  return "APPL (q4)";
}

// The state list of a model's test episodes: [(index, cell)].
std::vector<std::pair<int, std::string>> States(const Exp1ModelRecord& model) {
  std::vector<std::pair<int, std::string>> out;
  for (const auto& e : model.test.episodes) out.emplace_back(e.index, e.cell);
  return out;
}

std::string MdTable(const std::vector<std::string>& header, const std::vector<std::vector<std::string>>& rows) {
  std::ostringstream os;
  os << "|";
  for (const auto& h : header) os << " " << h << " |";
  os << "\n|";
  for (size_t i = 0; i < header.size(); ++i) os << (i == 0 ? "---|" : "---:|");
  os << "\n";
  for (const auto& r : rows) {
    os << "|";
    for (const auto& c : r) os << " " << c << " |";
    os << "\n";
  }
  return os.str();
}

std::string Csv(const std::vector<std::string>& header, const std::vector<std::vector<std::string>>& rows) {
  const auto field = [](const std::string& s) {
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string q = "\"";
    for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
    return q + "\"";
  };
  std::ostringstream os;
  for (size_t i = 0; i < header.size(); ++i) os << (i ? "," : "") << field(header[i]);
  os << "\n";
  for (const auto& r : rows) {
    for (size_t i = 0; i < r.size(); ++i) os << (i ? "," : "") << field(r[i]);
    os << "\n";
  }
  return os.str();
}

json IntervalJson(const Interval& i) { return {{"estimate", i.estimate}, {"lo", i.lo}, {"hi", i.hi}}; }

std::string WithInterval(const json& i) {
  return Pct(i.at("estimate").get<double>()) + " [" + Pct(i.at("lo").get<double>()) + ", " +
         Pct(i.at("hi").get<double>()) + "]";
}

std::string SvgEscape(const std::string& s) {
  std::string o;
  for (char ch : s) {
    if (ch == '&') o += "&amp;";
    else if (ch == '<') o += "&lt;";
    else if (ch == '>') o += "&gt;";
    else o += ch;
  }
  return o;
}

}  // namespace

std::string OodPlotSvg(const std::vector<std::string>& tasks, const std::vector<int>& ns, const json& per_task,
                       const json& macro) {
  static const std::map<std::string, std::string> color = {
      {"B0", "#7f7f7f"}, {"B1", "#1f77b4"}, {"q1", "#ff7f0e"}, {"q3", "#2ca02c"}, {"q4", "#d62728"}};
  std::vector<std::pair<std::string, const json*>> panels;
  for (const auto& t : tasks) panels.emplace_back(t, &per_task.at(t));
  if (tasks.size() > 1) panels.emplace_back("macro (mean over tasks)", &macro);
  const int pw = 250, ph = 210, cols = std::min<int>(3, static_cast<int>(panels.size()));
  const int rows = (static_cast<int>(panels.size()) + cols - 1) / cols;
  const int legend_h = 48, width = std::max(cols * pw + 20, 470), height = rows * ph + legend_h + 10;
  std::ostringstream os;
  os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
     << "\" viewBox=\"0 0 " << width << " " << height << "\" font-family=\"Helvetica, Arial, sans-serif\">\n";
  os << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  // Legend.
  int lx = 20;
  for (const char* s : kExp1Systems) {
    os << "<line x1=\"" << lx << "\" y1=\"18\" x2=\"" << lx + 22 << "\" y2=\"18\" stroke=\"" << color.at(s)
       << "\" stroke-width=\"2.5\"/><circle cx=\"" << lx + 11 << "\" cy=\"18\" r=\"3.5\" fill=\"" << color.at(s)
       << "\"/><text x=\"" << lx + 28 << "\" y=\"22\" font-size=\"12\">" << s << "</text>\n";
    lx += 70;
  }
  os << "<text x=\"20\" y=\"40\" font-size=\"11\" fill=\"#555\">test OOD success (%) against N; "
     << "bars: 95% paired bootstrap intervals</text>\n";
  for (size_t p = 0; p < panels.size(); ++p) {
    const int ox = 10 + static_cast<int>(p % cols) * pw, oy = legend_h + static_cast<int>(p / cols) * ph;
    const int x0 = ox + 42, x1 = ox + pw - 14, y0 = oy + 28, y1 = oy + ph - 34;
    const double pad = 22;  // keeps the first and last N (and their offset markers) inside the frame
    const auto X = [&](size_t i) {
      return ns.size() == 1 ? 0.5 * (x0 + x1)
                            : x0 + pad + (x1 - x0 - 2 * pad) * static_cast<double>(i) / (ns.size() - 1);
    };
    const auto Y = [&](double v) { return y1 - (y1 - y0) * v; };
    os << "<text x=\"" << 0.5 * (x0 + x1) << "\" y=\"" << oy + 18 << "\" font-size=\"13\" text-anchor=\"middle\">"
       << SvgEscape(panels[p].first) << "</text>\n";
    for (int g = 0; g <= 100; g += 25) {
      os << "<line x1=\"" << x0 << "\" y1=\"" << Y(g / 100.0) << "\" x2=\"" << x1 << "\" y2=\"" << Y(g / 100.0)
         << "\" stroke=\"#e5e5e5\"/><text x=\"" << x0 - 6 << "\" y=\"" << Y(g / 100.0) + 4
         << "\" font-size=\"10\" text-anchor=\"end\">" << g << "</text>\n";
    }
    for (size_t i = 0; i < ns.size(); ++i)
      os << "<text x=\"" << X(i) << "\" y=\"" << y1 + 16 << "\" font-size=\"10\" text-anchor=\"middle\">N="
         << ns[i] << "</text>\n";
    os << "<rect x=\"" << x0 << "\" y=\"" << y0 << "\" width=\"" << x1 - x0 << "\" height=\"" << y1 - y0
       << "\" fill=\"none\" stroke=\"#999\"/>\n";
    int k = 0;
    for (const char* s : kExp1Systems) {
      const json& series = panels[p].second->at(s);
      const double dx = (k++ - 2) * 3.0;  // small offsets keep overlapping points visible
      std::ostringstream path;
      for (size_t i = 0; i < ns.size(); ++i) {
        const json& v = series.at(i);
        const double x = X(i) + dx, y = Y(v.at("estimate").get<double>());
        path << (i ? " L" : "M") << x << " " << y;
        if (v.contains("lo"))
          os << "<line x1=\"" << x << "\" y1=\"" << Y(v.at("lo").get<double>()) << "\" x2=\"" << x << "\" y2=\""
             << Y(v.at("hi").get<double>()) << "\" stroke=\"" << color.at(s) << "\" stroke-opacity=\"0.6\"/>\n";
        os << "<circle cx=\"" << x << "\" cy=\"" << y << "\" r=\"3\" fill=\"" << color.at(s) << "\"/>\n";
      }
      os << "<path d=\"" << path.str() << "\" fill=\"none\" stroke=\"" << color.at(s) << "\" stroke-width=\"2\"/>\n";
    }
  }
  os << "</svg>\n";
  return os.str();
}

void Exp1ReportOptions::Validate() const {
  agent::RequireOption(resamples >= 100 && resamples <= 1000000, "exp1 report", "resamples", std::to_string(resamples),
                       "expected an integer in [100, 1000000]");
  agent::RequireOption(level > 0 && level < 1, "exp1 report", "level", FormatDouble(level), "expected a number in (0, 1)");
}

Exp1Report WriteExp1Report(const fs::path& out, const Exp1ReportOptions& options) {
  options.Validate();
  std::error_code ec;
  APPL_CHECK(fs::is_regular_file(out / "config.json", ec), "exp1 report: '", out.string(),
             "' holds no config.json (is it the --out directory of appl exp1?)");
  const json config = json::parse(ReadFile(out / "config.json"));
  const std::string command = !options.command.empty() ? options.command : config.value("command", "");
  APPL_CHECK(config.value("format", "") == "appl-exp1-config", "exp1 report: '", (out / "config.json").string(),
             "' is not an exp1 configuration");

  // The finished conditions; they must form a full grid.  A condition without its
  // condition.json is taken from results.json when that holds it: the committed form of a
  // run (docs/results/) keeps only config.json and results.json.
  std::map<std::pair<std::string, int>, json> stored;
  if (fs::is_regular_file(out / "results.json", ec)) {
    const json previous = json::parse(ReadFile(out / "results.json"));
    for (const auto& c : previous.value("conditions", json::array()))
      stored[{c.at("task").get<std::string>(), c.at("n").get<int>()}] = c;
  }
  std::vector<std::string> tasks;
  std::vector<int> ns;
  std::map<std::pair<std::string, int>, Exp1ConditionRecord> conditions;
  for (const auto& t : config.at("tasks"))
    for (const auto& n : config.at("ns")) {
      const std::pair<std::string, int> key = {t.get<std::string>(), n.get<int>()};
      const fs::path p = ConditionDir(out, key.first, key.second) / "condition.json";
      if (fs::exists(p, ec))
        conditions[key] = Exp1ConditionRecord::FromJson(json::parse(ReadFile(p)));
      else if (stored.count(key))
        conditions[key] = Exp1ConditionRecord::FromJson(stored.at(key));
      else
        continue;
      if (std::find(tasks.begin(), tasks.end(), t) == tasks.end()) tasks.push_back(t);
      if (std::find(ns.begin(), ns.end(), n.get<int>()) == ns.end()) ns.push_back(n);
    }
  APPL_CHECK(!conditions.empty(), "exp1 report: '", out.string(), "' holds no finished condition yet");
  std::sort(ns.begin(), ns.end());
  std::vector<std::string> missing;
  for (const auto& t : tasks)
    for (int n : ns)
      if (!conditions.count({t, n})) missing.push_back(t + " N=" + std::to_string(n));
  APPL_CHECK(missing.empty(), "exp1 report: the finished conditions do not form a full tasks x N grid; missing: ",
             Join(missing, ", "), " (run appl exp1 again on '", out.string(), "' to finish them)");

  // Test states per task (identical for every model), and the series.
  std::vector<BootstrapTask> bt;
  json test_states = json::object();
  json absent = json::array();  // systems without a model
  for (const auto& t : tasks) {
    BootstrapTask task;
    task.task = t;
    std::vector<std::pair<int, std::string>> states;
    for (int n : ns)
      for (const auto& [id, m] : conditions.at({t, n}).models) {
        if (!m.valid) continue;
        const auto s = States(m);
        if (states.empty()) states = s;
        APPL_CHECK(s == states, "exp1 report: task '", t, "': model ", id, " at N=", n,
                   " was tested on other states than the task's other models");
      }
    APPL_CHECK(!states.empty(), "exp1 report: task '", t, "' has no trained model");
    json list = json::array();
    for (const auto& [index, cell] : states) {
      task.cells.push_back(cell);
      list.push_back({{"index", index}, {"cell", cell}});
    }
    test_states[t] = list;
    for (int n : ns) {
      const Exp1ConditionRecord& c = conditions.at({t, n});
      for (const char* s : kExp1Systems) {
        std::vector<uint8_t> y(states.size(), 0);
        if (const Exp1ModelRecord* m = c.SystemModel(s)) {
          for (size_t i = 0; i < y.size(); ++i) y[i] = m->test.episodes.at(i).success ? 1 : 0;
        } else {
          absent.push_back({{"task", t}, {"n", n}, {"system", s}, {"model", agent::OptionalStringJson(c.systems.at(s))}});
        }
        task.series[SeriesId(s, n)] = std::move(y);
      }
    }
    bt.push_back(std::move(task));
  }
  BootstrapOptions bo;
  bo.resamples = options.resamples;
  bo.seed = options.seed;
  bo.level = options.level;
  const Bootstrap boot(bt, bo);

  const auto macro = [&](const std::string& s, int n, auto metric) {
    return [&, s, n, metric](const RatesView& v) {
      double sum = 0;
      for (const auto& t : tasks) sum += metric(v.At(t, SeriesId(s, n)));
      return sum / static_cast<double>(tasks.size());
    };
  };
  const auto iid = [](const GroupRates& r) { return r.iid; };
  const auto ood = [](const GroupRates& r) { return r.ood(); };
  const auto mean_ood = [&](const std::string& s) {
    return [&, s](const RatesView& v) {
      double sum = 0;
      for (int n : ns) sum += macro(s, n, ood)(v);
      return sum / static_cast<double>(ns.size());
    };
  };

  // Summary numbers (fractions in [0, 1]).
  json main_rows = json::object(), intervals = json::object(), differences = json::object(),
       per_task = json::object(), plot_task = json::object(), plot_macro = json::object();
  for (const char* s : kExp1Systems) {
    for (int n : ns) {
      const std::string key = std::to_string(n);
      const Interval i_ood = boot.Summarize(macro(s, n, ood));
      main_rows[s][key] = {{"iid", boot.Estimate(macro(s, n, iid))}, {"ood", i_ood.estimate}};
      intervals[s][key] = IntervalJson(i_ood);
      plot_macro[s].push_back(IntervalJson(i_ood));
      for (const auto& t : tasks) {
        const GroupRates& g = boot.Original(t, SeriesId(s, n));
        const Interval i = boot.Summarize([&](const RatesView& v) { return v.At(t, SeriesId(s, n)).ood(); });
        per_task[t][s][key] = {{"iid", g.iid}, {"c", g.c}, {"e", g.e}, {"ood", g.ood()}, {"ood_interval", IntervalJson(i)}};
        plot_task[t][s].push_back(IntervalJson(i));
      }
    }
    const Interval m = boot.Summarize(mean_ood(s));
    main_rows[s]["mean_ood"] = m.estimate;
    intervals[s]["mean"] = IntervalJson(m);
  }
  // Paired differences: the same resampled states for both systems of a difference.
  const std::vector<std::pair<std::string, std::string>> pairs = {{"q4", "B0"}, {"q4", "B1"}, {"q3", "B1"}, {"q4", "q3"}};
  for (const auto& [a, b] : pairs) {
    const std::string name = a + " - " + b;
    for (int n : ns)
      differences[name][std::to_string(n)] = IntervalJson(boot.Summarize(
          [&, n](const RatesView& v) { return macro(a, n, ood)(v) - macro(b, n, ood)(v); }));
    differences[name]["mean"] =
        IntervalJson(boot.Summarize([&](const RatesView& v) { return mean_ood(a)(v) - mean_ood(b)(v); }));
  }

  // Tables.
  Exp1Report report;
  std::vector<fs::path> files;
  const auto write = [&](const fs::path& rel, const std::string& text) {
    WriteFileAtomic(out / rel, text);
    files.push_back(out / rel);
  };
  const auto bold_best = [](std::vector<std::vector<std::string>>& rows, const std::vector<std::vector<double>>& v) {
    for (size_t col = 0; col < v.front().size(); ++col) {
      double best = -1, worst = 2;
      for (const auto& r : v) best = std::max(best, r[col]), worst = std::min(worst, r[col]);
      if (best - worst < 1e-12) continue;  // a column where every system ties has no best
      for (size_t r = 0; r < v.size(); ++r)
        if (std::fabs(v[r][col] - best) < 1e-12) rows[r][col + 1] = "**" + rows[r][col + 1] + "**";
    }
  };
  {
    std::vector<std::string> header = {"Method"}, csv_header = {"system"};
    for (int n : ns) {
      header.push_back("N=" + std::to_string(n) + " IID");
      header.push_back("N=" + std::to_string(n) + " OOD");
      csv_header.push_back("iid_n" + std::to_string(n));
      csv_header.push_back("ood_n" + std::to_string(n));
    }
    header.push_back("Mean OOD");
    csv_header.push_back("mean_ood");
    std::vector<std::vector<std::string>> md, csv;
    std::vector<std::vector<double>> values;
    for (const char* s : kExp1Systems) {
      std::vector<std::string> r = {SystemLabel(s)}, c = {s};
      std::vector<double> v;
      for (int n : ns)
        for (const char* g : {"iid", "ood"}) {
          const double x = main_rows[s][std::to_string(n)][g].get<double>();
          r.push_back(Pct(x));
          c.push_back(FormatFixed(100 * x, 4));
          v.push_back(x);
        }
      const double m = main_rows[s]["mean_ood"].get<double>();
      r.push_back(Pct(m));
      c.push_back(FormatFixed(100 * m, 4));
      v.push_back(m);
      md.push_back(r);
      csv.push_back(c);
      values.push_back(v);
    }
    bold_best(md, values);
    report.main_markdown = MdTable(header, md);
    write("tables/main.md", report.main_markdown);
    write("tables/main.csv", Csv(csv_header, csv));
  }
  std::string per_task_md, intervals_md;
  {
    std::vector<std::string> header = {"Task", "System"};
    for (int n : ns)
      for (const char* g : {"IID", "C", "E", "OOD"}) header.push_back("N=" + std::to_string(n) + " " + g);
    std::vector<std::vector<std::string>> md, csv;
    for (const auto& t : tasks)
      for (const char* s : kExp1Systems) {
        std::vector<std::string> r = {t, s};
        for (int n : ns)
          for (const char* g : {"iid", "c", "e", "ood"}) r.push_back(Pct(per_task[t][s][std::to_string(n)][g].get<double>()));
        md.push_back(r);
      }
    std::vector<std::string> csv_header = {"task", "system", "n", "model", "iid", "c", "e", "ood", "ood_lo", "ood_hi"};
    for (const auto& t : tasks)
      for (const char* s : kExp1Systems)
        for (int n : ns) {
          const json& e = per_task[t][s][std::to_string(n)];
          const std::optional<std::string>& model = conditions.at({t, n}).systems.at(s);
          csv.push_back({t, s, std::to_string(n), model.value_or(""),
                         FormatFixed(100 * e["iid"].get<double>(), 4), FormatFixed(100 * e["c"].get<double>(), 4),
                         FormatFixed(100 * e["e"].get<double>(), 4), FormatFixed(100 * e["ood"].get<double>(), 4),
                         FormatFixed(100 * e["ood_interval"]["lo"].get<double>(), 4),
                         FormatFixed(100 * e["ood_interval"]["hi"].get<double>(), 4)});
        }
    per_task_md = MdTable(header, md);
    write("tables/per_task.md", per_task_md);
    write("tables/per_task.csv", Csv(csv_header, csv));
  }
  {
    std::vector<std::string> header = {"System"};
    for (int n : ns) header.push_back("N=" + std::to_string(n));
    header.push_back("Mean");
    std::vector<std::vector<std::string>> md, csv;
    const auto add = [&](const std::string& name, const json& row) {
      std::vector<std::string> r = {name};
      for (int n : ns) {
        r.push_back(WithInterval(row[std::to_string(n)]));
        csv.push_back({name, std::to_string(n), FormatFixed(100 * row[std::to_string(n)]["estimate"].get<double>(), 4),
                       FormatFixed(100 * row[std::to_string(n)]["lo"].get<double>(), 4),
                       FormatFixed(100 * row[std::to_string(n)]["hi"].get<double>(), 4)});
      }
      r.push_back(WithInterval(row["mean"]));
      csv.push_back({name, "mean", FormatFixed(100 * row["mean"]["estimate"].get<double>(), 4),
                     FormatFixed(100 * row["mean"]["lo"].get<double>(), 4),
                     FormatFixed(100 * row["mean"]["hi"].get<double>(), 4)});
      md.push_back(r);
    };
    for (const char* s : kExp1Systems) add(s, intervals[s]);
    for (const auto& [a, b] : pairs) add(a + " - " + b, differences[a + " - " + b]);
    intervals_md = MdTable(header, md);
    write("tables/intervals.md", intervals_md);
    write("tables/intervals.csv", Csv({"system", "n", "ood", "lo", "hi"}, csv));
  }
  write("ood_vs_n.svg", OodPlotSvg(tasks, ns, plot_task, plot_macro));

  // One page: command, tables, plot, selections, where q4 does not beat B1, timings.
  {
    std::ostringstream md;
    md << "# Exp. 1 results: " << Join(tasks, ", ") << "\n\n";
    md << "Preset `" << config.at("preset").get<std::string>() << "` (recipe `"
       << config.at("recipe").value("name", "?") << "`), designer `" << config.at("agent").get<std::string>()
       << "`, rollout seed " << config.at("seed").get<uint64_t>() << "; test success in %, each split weighting its"
       << " cells equally, OOD = mean(C, E), macro = mean over the " << tasks.size() << " task"
       << (tasks.size() == 1 ? "" : "s") << ".";
    if (!command.empty()) md << "\n\nCommand: `" << command << "`";
    md << "\n\n## Main table (macro over tasks)\n\n" << report.main_markdown;
    md << "\n## OOD with 95% paired stratified bootstrap intervals (" << options.resamples << " resamples)\n\n"
       << intervals_md;
    md << "\nIntervals are over test states, conditional on the trained models: they do not measure variation "
          "across training seeds or designs.\n";
    md << "\n## Per task\n\n" << per_task_md;
    md << "\n![OOD success vs N](ood_vs_n.svg)\n";
    md << "\n## Selections and timings\n\n";
    std::vector<std::vector<std::string>> rows;
    std::vector<std::string> ties, rederived;
    for (const auto& t : tasks)
      for (int n : ns) {
        const Exp1ConditionRecord& c = conditions.at({t, n});
        const auto sys = [&](const char* s) {
          const std::optional<std::string>& id = c.systems.at(s);
          if (!id) return std::string("null");
          const auto m = c.models.find(*id);
          const std::string f = m != c.models.end() && m->second.family ? *m->second.family : "";
          return *id + (f.empty() ? "" : " (" + f + ")");
        };
        const auto by = [&](const char* s) {
          const auto sel = c.selections.find(s);
          return sel == c.selections.end() ? std::string("-") : sel->second.rule.decided_by;
        };
        std::vector<std::string> machines;
        for (const auto& m : c.Machines()) machines.push_back(m.Summary());
        rows.push_back({t, std::to_string(n), sys("q3"), by("q3"), sys("q4"), by("q4"),
                        FormatFixed(c.work.seconds / 60.0, 1), std::to_string(c.work.trainings),
                        machines.empty() ? "not recorded" : Join(machines, "; ")});
        for (const auto& [slot, sel] : c.selections) {
          const std::string name = t + " N=" + std::to_string(n) + " " + slot;
          const auto id = [](const std::optional<std::string>& x) { return x.value_or("null"); };
          if (sel.rule.decided_by != "score") ties.push_back(name + ": " + sel.rule.decision);
          if (sel.previous)
            rederived.push_back(name + ": " + id(sel.previous->candidate) + " (rule " +
                                std::to_string(sel.previous->rule_version) + ", decided by " +
                                sel.previous->decided_by + ") -> " + id(sel.candidate) + " (rule " +
                                std::to_string(sel.rule.version) + ", decided by " + sel.rule.decided_by + ")" +
                                (sel.previous->candidate != sel.candidate ? ": changed" : ": unchanged"));
        }
      }
    md << MdTable({"Task", "N", "q3", "q3 decided by", "q4", "q4 decided by", "minutes", "trainings", "machine"}, rows);
    md << "\nMinutes are the wall time of the run that did the condition's work (cached steps cost nothing). "
          "Machine: CPU, the ISA of ATen's / oneDNN's kernels and the intra-op threads of every process that "
          "measured the condition (results are bitwise repeatable only on the same; see docs/results/README.md).\n";
    if (!ties.empty()) {
      md << "\n### Selections decided by a tie-break\n\n";
      for (const auto& x : ties) md << "- " << x << "\n";
    }
    if (!rederived.empty()) {
      md << "\n### Selections re-derived from recorded dev results\n\n"
            "These conditions were recorded under an earlier selection rule; q3 and q4 are recomputed from the "
            "recorded dev scores, latencies and parameters (no model retrained):\n\n";
      for (const auto& x : rederived) md << "- " << x << "\n";
    }
    std::vector<std::string> notes;
    for (const auto& t : tasks)
      for (int n : ns) {
        const double q4 = per_task[t]["q4"][std::to_string(n)]["ood"].get<double>();
        const double b1 = per_task[t]["B1"][std::to_string(n)]["ood"].get<double>();
        if (q4 <= b1 + 1e-12)
          notes.push_back(t + " N=" + std::to_string(n) + ": q4 " + Pct(q4) + " vs B1 " + Pct(b1));
      }
    md << "\n## Where q4 does not beat B1 (test OOD)\n\n";
    if (notes.empty()) md << "None: q4 exceeds B1 in every condition.\n";
    for (const auto& s : notes) md << "- " << s << "\n";
    if (!absent.empty()) {
      md << "\n## Systems without a model (scored 0)\n\n";
      for (const auto& a : absent)
        md << "- " << a.at("task").get<std::string>() << " N=" << a.at("n").get<int>() << ": "
           << a.at("system").get<std::string>() << " (" << a.at("model").dump() << ")\n";
    }
    write("report.md", md.str());
  }

  json conds = json::array();
  for (const auto& t : tasks)
    for (int n : ns) conds.push_back(conditions.at({t, n}).ToJson());
  report.results = {{"format", kResultsFormat},
                    {"version", 1},
                    {"config", config},
                    {"command", command},
                    {"bootstrap", {{"resamples", options.resamples}, {"seed", options.seed}, {"level", options.level}}},
                    {"test_states", test_states},
                    {"summary",
                     {{"tasks", tasks},
                      {"ns", ns},
                      {"main", main_rows},
                      {"intervals", intervals},
                      {"differences", differences},
                      {"per_task", per_task},
                      {"absent", absent}}},
                    {"conditions", conds}};
  WriteFileAtomic(out / "results.json", report.results.dump(1) + "\n");
  report.files.push_back(out / "results.json");
  report.files.insert(report.files.end(), files.begin(), files.end());
  return report;
}

}  // namespace appl::eval
