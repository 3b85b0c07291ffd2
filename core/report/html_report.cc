#include "core/report/html_report.h"

#include <filesystem>
#include <set>

#include <fmt/format.h>

#include "core/common/fs.h"
#include "core/common/text.h"
#include "core/report/svg_plot.h"
#include "core/report/text_diff.h"
#include "core/report/training_curves.h"

namespace aro {

namespace fs = std::filesystem;

namespace {

// No external resource of any kind: the page must render from the file alone.
constexpr char kHead[] = R"(<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; style-src 'unsafe-inline'; img-src data:; media-src 'self' data: file:">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{}</title>
<style>
body{{font:14px/1.45 sans-serif;margin:24px auto;max-width:1180px;padding:0 16px;color:#1d1d24}}
h1{{font-size:22px;margin:0 0 4px}} h2{{font-size:18px;margin:28px 0 8px;border-bottom:1px solid #ddd}}
h3{{font-size:15px;margin:18px 0 6px}} .muted{{color:#666}}
.outcome{{padding:10px 14px;border-radius:6px;margin:10px 0;font-size:15px}}
.ok{{background:#e5f6e8;border:1px solid #9bd3a5}} .no{{background:#fdf0e2;border:1px solid #f0c48e}}
table{{border-collapse:collapse;margin:6px 0}} td,th{{border:1px solid #ddd;padding:3px 8px;text-align:left}}
td.num{{text-align:right;font-variant-numeric:tabular-nums}} th{{background:#f4f4f7}}
pre{{background:#f6f6f9;border:1px solid #e2e2e8;padding:8px;overflow-x:auto;font-size:12px;line-height:1.35}}
.add{{background:#e6f6ea;display:block}} .del{{background:#fbe9e9;display:block}}
.plots{{display:flex;flex-wrap:wrap;gap:10px}} .plot-box h4{{margin:4px 0;font-size:13px}}
img.keyframes{{max-width:100%;border:1px solid #ddd}} video{{max-width:640px;width:100%}}
details{{margin:4px 0}} summary{{cursor:pointer}}
</style></head><body>
)";

std::string Num(double v) { return std::isfinite(v) ? fmt::format("{:.4g}", v) : "-"; }

// a spread that is float noise around `mean` reads as 0
double Spread(double std, double mean) { return std::fabs(std) < 1e-9 * std::max(1.0, std::fabs(mean)) ? 0 : std; }

std::optional<std::string> DataUrl(const std::string& mime, const std::string& path) {
  if (!FileExists(path)) return std::nullopt;
  auto bytes = ReadFile(path);
  if (!bytes) return std::nullopt;
  return "data:" + mime + ";base64," + Base64Encode(*bytes);
}

std::string Pre(const std::string& code) { return "<pre>" + HtmlEscape(code) + "</pre>"; }

std::string DiffHtml(const std::string& old_code, const std::string& new_code) {
  std::string out = "<pre class=\"diff\">";
  for (const DiffLine& d : LineDiff(old_code, new_code)) {
    const char* cls = d.kind == DiffLine::kAdded ? "add" : d.kind == DiffLine::kRemoved ? "del" : "";
    const char* mark = d.kind == DiffLine::kAdded ? "+ " : d.kind == DiffLine::kRemoved ? "- " : "  ";
    out += *cls ? fmt::format("<span class=\"{}\">{}{}</span>", cls, mark, HtmlEscape(d.text))
                : mark + HtmlEscape(d.text) + "\n";
  }
  return out + "</pre>";
}

// What the report shows of one candidate.
struct CandidateData {
  CandidateSummary summary;
  std::string reward;
  std::optional<MetricsRecord> metrics;
  TrainingCurves curves;
};

std::vector<CandidateData> ReadCandidates(const RunStore& store, const IterationSummary& it) {
  std::vector<CandidateData> out;
  for (const CandidateSummary& c : it.candidates) {
    CandidateData d;
    d.summary = c;
    if (auto code = store.ReadAccepted(CodeKind::kReward, it.iteration, c.candidate)) d.reward = code->code;
    d.metrics = store.ReadMetrics(it.iteration, c.candidate);
    const TrainLog log = store.ReadTrainLog(it.iteration, c.candidate);
    for (const TrainingRecord& r : log) AddTrainingRecord(r, &d.curves);
    d.curves.bad_lines += log.unreadable;
    out.push_back(std::move(d));
  }
  return out;
}

std::string OutcomeHtml(const RunRecord& run, const RunSummary& s) {
  const bool ok = s.status == RunStatus::kSatisfied;
  std::string what;
  if (ok) {
    what = fmt::format("Satisfied: iteration {}, candidate {}, task_score {}", s.best_iteration,
                       s.best_candidate, ScoreText(s.best_score));
  } else if (s.best_iteration >= 0) {
    what = fmt::format("{} after {} iteration(s); best so far: iteration {}, candidate {}, task_score {}",
                       RunStatusName(s.status), s.iterations.size(), s.best_iteration, s.best_candidate,
                       ScoreText(s.best_score));
  } else {
    what = fmt::format("{}: no candidate was scored", RunStatusName(s.status));
  }
  if (!s.message.empty()) what += " (" + s.message + ")";
  return fmt::format(
      "<h1>{}</h1><div class=\"muted\">robot <b>{}</b> &middot; LLM {} &middot; {} iteration(s) of "
      "{} candidate(s), {} env steps each &middot; wall time {:.0f} s &middot; {} tokens</div>"
      "<div id=\"outcome\" class=\"outcome {}\" data-status=\"{}\" data-best-score=\"{}\">{}</div>",
      HtmlEscape(run.task), HtmlEscape(fs::path(run.robot).stem().string()), HtmlEscape(run.llm.provider),
      s.config.iterations, s.config.candidates, s.config.steps, s.wall_s,
      s.prompt_tokens + s.completion_tokens, ok ? "ok" : "no", RunStatusName(s.status),
      ScoreText(s.best_score), HtmlEscape(what));
}

std::string IterationsTable(const RunSummary& s) {
  std::string out = "<table id=\"iterations\"><tr><th>iteration</th><th>candidates (task_score)</th>"
                    "<th>best</th><th>verdict</th><th>wall time</th></tr>";
  for (const IterationSummary& it : s.iterations) {
    std::string cands;
    for (const CandidateSummary& c : it.candidates)
      cands += fmt::format("{}{}: {} ({})", cands.empty() ? "" : ", ", c.candidate,
                           CandidateStatusName(c.status), ScoreText(c.task_score));
    out += fmt::format("<tr><td><a href=\"#iter{0}\">{0}</a></td><td>{1}</td><td class=\"num\">{2}</td>"
                       "<td>{3}</td><td class=\"num\">{4:.0f} s</td></tr>",
                       it.iteration, HtmlEscape(cands), ScoreText(it.best_score),
                       !it.judged ? "not judged" : it.satisfied ? "satisfied" : "not satisfied", it.wall_s);
  }
  return out + "</table>";
}

// task_score of each candidate index over the iterations
std::string ScoresAcrossIterations(const RunSummary& s) {
  std::map<int, Series> by_candidate;
  for (const IterationSummary& it : s.iterations)
    for (const CandidateSummary& c : it.candidates)
      if (c.task_score >= 0) by_candidate[c.candidate].Add(it.iteration, c.task_score);
  std::vector<PlotLine> lines;
  for (const auto& [cand, series] : by_candidate)
    lines.push_back({&series, fmt::format("candidate {}", cand), PaletteColor(cand)});
  SvgPlotOptions o;
  o.title = "task_score by iteration";
  o.x_title = "iteration";
  o.x_unit = AxisUnit::kCount;
  o.markers = true;
  o.y_unit_interval = true;
  return "<div class=\"plot-box\"><h4>task_score of every candidate, by iteration</h4>" +
         SvgLinePlot(lines, o) + "</div>";
}

std::string MetricsTable(int iteration, const std::vector<CandidateData>& cands) {
  std::string rows;
  for (const CandidateData& c : cands) {
    if (!c.metrics) continue;
    for (const auto& [key, m] : c.metrics->metrics)
      rows += fmt::format(
          "<tr><td>{0}</td><td>{1}</td><td class=\"num metric\" data-iter=\"{2}\" data-cand=\"{0}\" "
          "data-key=\"{1}\">{3}</td><td class=\"num\">{4}</td><td class=\"num\">{5}</td>"
          "<td class=\"num\">{6}</td><td class=\"num\">{7}</td></tr>",
          c.summary.candidate, HtmlEscape(key), iteration, Num(m.mean), Num(Spread(m.std, m.mean)), Num(m.min), Num(m.max), m.n);
  }
  if (rows.empty()) return "<p class=\"muted\">No candidate was evaluated.</p>";
  return "<table class=\"metrics\"><tr><th>candidate</th><th>metric</th><th>mean</th><th>std</th>"
         "<th>min</th><th>max</th><th>episodes</th></tr>" + rows + "</table>";
}

// What the product measured from each candidate's episodes, beside the
// evaluation function's metrics: the facts no generated code wrote.
std::string PhysicsFactsTable(const std::vector<CandidateData>& cands) {
  std::string rows;
  for (const CandidateData& c : cands) {
    if (!c.metrics || !c.metrics->physics_facts) continue;
    const PhysicsFacts& f = *c.metrics->physics_facts;
    std::string feet;
    for (const auto& [foot, fraction] : f.foot_contact_fraction)
      feet +=
          fmt::format("{}{} {:.0f}%", feet.empty() ? "" : ", ", HtmlEscape(foot), 100 * fraction);
    rows += fmt::format(
        "<tr class=\"facts\" data-cand=\"{}\"><td>{}</td><td class=\"num\">{:.0f}%</td>"
        "<td class=\"num upside-down\">{:.0f}%</td><td class=\"num\">{:.0f}</td>"
        "<td class=\"num\">{} of {}</td><td class=\"num\">{:+.2f}, {:+.2f}, {:+.2f}</td>"
        "<td class=\"num\">{:.3f} ({:.3f}..{:.3f})</td><td "
        "class=\"num\">{:+.0f}</td><td>{}</td></tr>",
        c.summary.candidate, c.summary.candidate, 100 * f.upright_fraction,
        100 * f.upside_down_fraction, f.mean_tilt_deg, f.fallen_episodes, f.episodes,
        f.mean_velocity[0], f.mean_velocity[1], f.mean_velocity[2], f.root_height_mean,
        f.root_height_min, f.root_height_max, f.heading_change_deg, feet.empty() ? "-" : feet);
  }
  if (rows.empty()) return "";
  return "<h3>Physics facts</h3><p class=\"muted\">Measured by ARO from the recorded episodes with "
         "the simulator alone; no generated code wrote them.</p><table class=\"metrics\"><tr>"
         "<th>candidate</th><th>upright</th><th>upside down</th><th>mean tilt (deg)</th>"
         "<th>fallen episodes</th><th>mean velocity x, y, z (m/s)</th><th>root height (m)</th>"
         "<th>heading change (deg)</th><th>feet on the ground</th></tr>" +
         rows + "</table>";
}

std::string PlotBox(const std::string& title, const std::vector<PlotLine>& lines) {
  SvgPlotOptions o;
  o.title = title;
  return "<div class=\"plot-box\"><h4>" + HtmlEscape(title) + "</h4>" + SvgLinePlot(lines, o) + "</div>";
}

// every candidate of the iteration in each plot
std::string CurvesHtml(const std::vector<CandidateData>& cands) {
  auto lines_of = [&cands](const std::function<const Series*(const TrainingCurves&)>& pick) {
    std::vector<PlotLine> lines;
    for (const CandidateData& c : cands)
      if (const Series* s = pick(c.curves))
        lines.push_back({s, fmt::format("candidate {}", c.summary.candidate), PaletteColor(c.summary.candidate)});
    return lines;
  };
  std::string out = "<div class=\"plots\">";
  out += PlotBox("episode return", lines_of([](const TrainingCurves& t) { return &t.episode_return; }));
  out += PlotBox("evaluation mean return", lines_of([](const TrainingCurves& t) { return &t.eval_return; }));
  bool any_score = false;
  for (const CandidateData& c : cands) any_score = any_score || !c.curves.eval_task_score.empty();
  if (any_score)
    out += PlotBox("evaluation task_score", lines_of([](const TrainingCurves& t) { return &t.eval_task_score; }));
  std::set<std::string> terms;
  for (const CandidateData& c : cands)
    for (const auto& [name, series] : c.curves.terms) terms.insert(name);
  for (const std::string& name : terms)
    out += PlotBox("reward term " + name + " (sum per episode)", lines_of([&name](const TrainingCurves& t) {
                     auto found = t.terms.find(name);
                     return found == t.terms.end() ? nullptr : &found->second;
                   }));
  return out + "</div>";
}

std::string MediaHtml(const RunStore& store, int it, int cand, const HtmlReportOptions& o) {
  const RunPaths& paths = store.paths();
  std::string out;
  if (auto png = DataUrl("image/png", paths.keyframes(it, cand)))
    out += fmt::format("<img class=\"keyframes\" alt=\"keyframes of iteration {} candidate {}\" src=\"{}\">",
                       it, cand, *png);
  const std::string video = paths.video(it, cand);
  if (!FileExists(video)) return out;
  std::string src;
  if (o.embed_video) {
    src = DataUrl("video/mp4", video).value_or("");
  } else {
    std::error_code ec;
    const fs::path base = fs::absolute(fs::path(o.out_file.empty() ? "report.html" : o.out_file)).parent_path();
    src = fs::relative(fs::absolute(video), base, ec).generic_string();
    if (ec || src.empty()) src = fs::absolute(video).generic_string();
  }
  out += fmt::format("<div><video controls preload=\"metadata\" src=\"{0}\"></video><br>"
                     "<a href=\"{0}\">video of iteration {1}, candidate {2}</a></div>",
                     HtmlEscape(src), it, cand);
  return out;
}

std::string VerdictHtml(const RunStore& store, int it) {
  auto v = store.ReadVerdict(it);
  if (!v) return "<p class=\"muted\">Not judged yet.</p>";
  std::string out = fmt::format("<p class=\"verdict\" data-satisfied=\"{}\"><b>{}</b>{}</p><p>{}</p>",
                                v->satisfied, v->satisfied ? "Satisfied" : "Not satisfied",
                                v->overridden ? " (the PE's verdict was overridden)" : "", HtmlEscape(v->analysis));
  if (!v->suggestions.empty()) {
    out += "<p>Suggestions:</p><ul>";
    for (const std::string& s : v->suggestions) out += "<li>" + HtmlEscape(s) + "</li>";
    out += "</ul>";
  }
  return out;
}

std::string IterationHtml(const RunStore& store, const IterationSummary& it, const std::string& previous_best,
                          const HtmlReportOptions& o) {
  const std::vector<CandidateData> cands = ReadCandidates(store, it);
  std::string out = fmt::format("<h2 id=\"iter{0}\">Iteration {0}</h2>", it.iteration);
  out += "<h3>Verdict</h3>" + VerdictHtml(store, it.iteration);
  out += "<h3>Metrics</h3>" + MetricsTable(it.iteration, cands);
  out += PhysicsFactsTable(cands);
  out += "<h3>Training</h3>" + CurvesHtml(cands);
  for (const CandidateData& c : cands) {
    out += fmt::format("<h3>Candidate {}: {}{}</h3>", c.summary.candidate, CandidateStatusName(c.summary.status),
                       c.summary.task_score >= 0 ? ", task_score " + ScoreText(c.summary.task_score) : "");
    if (!c.summary.reason.empty()) out += "<p class=\"muted\">" + HtmlEscape(c.summary.reason) + "</p>";
    out += MediaHtml(store, it.iteration, c.summary.candidate, o);
    if (c.reward.empty()) continue;
    out += "<details open><summary>reward code</summary>" + Pre(c.reward) + "</details>";
    if (!previous_best.empty())
      out += "<details><summary>reward code against the previous iteration's best</summary>" +
             DiffHtml(previous_best, c.reward) + "</details>";
  }
  if (auto eval = store.ReadAccepted(CodeKind::kEval, it.iteration, 0))
    out += "<details><summary>evaluation code</summary>" + Pre(eval->code) + "</details>";
  return out;
}

}  // namespace

Result<std::string> RunReportHtml(const RunStore& store, const HtmlReportOptions& options) {
  auto run = store.ReadRun();
  if (!run) return MakeError(run.error());
  auto summary = store.Summarize();
  if (!summary) return MakeError(summary.error());
  std::string html = fmt::format(kHead, HtmlEscape("ARO run: " + run->task));
  html += OutcomeHtml(*run, *summary);
  html += "<h2>Iterations</h2>" + IterationsTable(*summary) + ScoresAcrossIterations(*summary);
  std::string previous_best;
  for (const IterationSummary& it : summary->iterations) {
    html += IterationHtml(store, it, previous_best, options);
    if (it.best_candidate >= 0)
      if (auto code = store.ReadAccepted(CodeKind::kReward, it.iteration, it.best_candidate))
        previous_best = code->code;
  }
  return html + fmt::format("<p class=\"muted\">Run folder: {}</p></body></html>\n", HtmlEscape(store.root()));
}

std::string TaskTableHtml(const nlohmann::json& results, const std::string& title) {
  std::string html = fmt::format(kHead, HtmlEscape(title));
  int ok = 0;
  for (const auto& r : results) ok += r.value("success", false) ? 1 : 0;
  html += fmt::format("<h1>{}</h1><div id=\"outcome\" class=\"outcome {}\">{} of {} tasks satisfied</div>",
                      HtmlEscape(title), ok == static_cast<int>(results.size()) ? "ok" : "no", ok, results.size());
  html += "<table id=\"tasks\"><tr><th>robot</th><th>task</th><th>satisfied</th><th>task_score</th>"
          "<th>iterations</th><th>wall time</th><th>best candidate</th></tr>";
  for (const auto& r : results) {
    std::string thumb = "<span class=\"muted\">no keyframes</span>";
    const std::string dir = r.value("run", "");
    if (auto best = RunStore(dir).ReadBest(); best && best->iteration >= 0)
      if (auto png = DataUrl("image/png", RunStore(dir).paths().keyframes(best->iteration, best->candidate)))
        thumb = "<img class=\"keyframes\" style=\"max-width:320px\" alt=\"best candidate\" src=\"" + *png + "\">";
    const double score = r.contains("final") ? r["final"].value("task_score", -1.0) : -1.0;
    html += fmt::format("<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>"
                        "<td class=\"num\">{:.0f} s</td><td>{}</td></tr>",
                        HtmlEscape(r.value("robot", "")), HtmlEscape(r.value("task", "")),
                        r.value("success", false) ? "yes" : HtmlEscape(r.value("error", std::string("no"))),
                        ScoreText(score), r.value("iterations", 0), r.value("wall_s", 0.0), thumb);
  }
  return html + "</table></body></html>\n";
}

}  // namespace aro
