// The workbench's panels: drawing functions over WorkbenchState.
//
// [SECTION] helpers
// [SECTION] plots
// [SECTION] main window, tool bar, close dialog
// [SECTION] New run
// [SECTION] Iterations
// [SECTION] Prompts
// [SECTION] Code
// [SECTION] Training
// [SECTION] Rollout
// [SECTION] Verdict
// [SECTION] Log
// [SECTION] windows and help
#include <fmt/format.h>
#include <imgui.h>
#include <imgui_internal.h>
#include <imgui_stdlib.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "ui/workbench.h"

#include "core/report/svg_plot.h"

namespace aro {

namespace {

//-----------------------------------------------------------------------------
// [SECTION] helpers
//-----------------------------------------------------------------------------

const ImVec4 kGood(0.35f, 0.80f, 0.40f, 1.0f);
const ImVec4 kBad(0.95f, 0.40f, 0.35f, 1.0f);
const ImVec4 kWarn(0.95f, 0.80f, 0.30f, 1.0f);
const ImVec4 kBusy(0.40f, 0.70f, 1.00f, 1.0f);
const ImVec4 kDim(0.60f, 0.60f, 0.60f, 1.0f);

ImVec4 StatusColor(std::optional<RunStatus> status) {
  if (!status) return kDim;
  switch (*status) {
    case RunStatus::kSatisfied:
      return kGood;
    case RunStatus::kFailed:
    case RunStatus::kCancelled:
      return kBad;
    case RunStatus::kStopped:
    case RunStatus::kNotSatisfied:
      return kWarn;
    case RunStatus::kRunning:
      return kBusy;
  }
  return kDim;
}

ImVec4 StatusColor(CandidateStatus status) {
  switch (status) {
    case CandidateStatus::kEvaluated:
    case CandidateStatus::kTrained:
      return kGood;
    case CandidateStatus::kFailed:
      return kBad;
    case CandidateStatus::kTraining:
      return kBusy;
    case CandidateStatus::kInterrupted:
      return kWarn;
    case CandidateStatus::kPending:
      break;
  }
  return kDim;
}

// the color of a background job's message
ImVec4 JobColor(JobState state) {
  return state == JobState::kDone ? kGood : state == JobState::kRunning ? kBusy : kBad;
}

// long text, wrapped at the window edge (no format-buffer limit)
void WrappedText(const std::string& text) {
  ImGui::PushTextWrapPos(0.0f);
  ImGui::TextUnformatted(text.data(), text.data() + text.size());
  ImGui::PopTextWrapPos();
}

void HelpMarker(const char* text) {
  ImGui::SameLine();
  ImGui::TextDisabled("(?)");
  if (ImGui::IsItemHovered()) {
    ImGui::BeginTooltip();
    ImGui::PushTextWrapPos(ImGui::GetFontSize() * 30.0f);
    ImGui::TextUnformatted(text);
    ImGui::PopTextWrapPos();
    ImGui::EndTooltip();
  }
}

void PushMono(const WorkbenchState& s) {
  if (s.mono != nullptr) ImGui::PushFont(s.mono);
}
void PopMono(const WorkbenchState& s) {
  if (s.mono != nullptr) ImGui::PopFont();
}

std::string RunName(const WorkbenchState& s) {
  return s.run.dir.empty() ? "" : std::filesystem::path(s.run.dir).filename().string();
}

bool NoRun(const WorkbenchState& s) {
  if (s.run.loaded) return false;
  ImGui::TextDisabled(
      "No run is open. Start one in New run, or open a run folder there (File > Open).");
  if (!s.run.error.empty()) ImGui::TextColored(kBad, "%s", s.run.error.c_str());
  return true;
}

const CandidateView* NoCandidate(const WorkbenchState& s) {
  const CandidateView* c = s.selected_candidate();
  if (c == nullptr) ImGui::TextDisabled("Select a candidate in Iterations.");
  return c;
}

// the candidate of the previous iteration to diff against: its best, else the same index
const CandidateView* PreviousCandidate(const WorkbenchState& s, const CandidateView& c) {
  const IterationView* prev = s.run.iteration(c.iteration - 1);
  if (prev == nullptr) return nullptr;
  int best = prev->verdict ? prev->verdict->best_candidate : -1;
  if (const CandidateView* b = s.run.candidate(prev->index, best);
      b != nullptr && !b->reward_code.empty())
    return b;
  const CandidateView* same = s.run.candidate(prev->index, c.candidate);
  return same != nullptr && !same->reward_code.empty() ? same : nullptr;
}

//-----------------------------------------------------------------------------
// [SECTION] plots
//-----------------------------------------------------------------------------

}  // namespace

bool LogLinePasses(const std::string& filter, const std::string& line) {
  bool any_include = false, included = false;
  size_t start = 0;
  while (start <= filter.size()) {
    size_t comma = filter.find(',', start);
    if (comma == std::string::npos) comma = filter.size();
    std::string term = filter.substr(start, comma - start);
    start = comma + 1;
    const size_t b = term.find_first_not_of(" \t"), e = term.find_last_not_of(" \t");
    term = b == std::string::npos ? "" : term.substr(b, e - b + 1);
    if (term.empty() || term == "-") continue;
    if (term[0] == '-') {
      if (line.find(term.substr(1)) != std::string::npos) return false;
    } else {
      any_include = true;
      included = included || line.find(term) != std::string::npos;
    }
  }
  return !any_include || included;
}

namespace {

// a legend entry per drawn line, left to right in the plot's top margin
void DrawLegend(const std::vector<PlotLine>& lines, ImVec2 at, ImDrawList* draw) {
  const float box = ImGui::GetFontSize() * 0.6f;
  for (const PlotLine& l : lines) {
    if (l.series == nullptr || l.series->empty()) continue;
    const float mid = at.y + ImGui::GetFontSize() * 0.5f;
    draw->AddRectFilled(ImVec2(at.x, mid - box / 2), ImVec2(at.x + box, mid + box / 2), l.rgba);
    draw->AddText(ImVec2(at.x + box + 3, at.y), ImGui::GetColorU32(ImGuiCol_Text), l.label.c_str());
    at.x += box + 3 + ImGui::CalcTextSize(l.label.c_str()).x + 10;
  }
}

void DrawAxes(const PlotLayout& p, ImVec2 origin, ImDrawList* draw) {
  const ImU32 grid = ImGui::GetColorU32(ImGuiCol_Border, 0.45f);
  const ImU32 text = ImGui::GetColorU32(ImGuiCol_TextDisabled);
  auto at = [origin](double x, double y) {
    return ImVec2(origin.x + static_cast<float>(x), origin.y + static_cast<float>(y));
  };
  for (double y : p.y_grid) draw->AddLine(at(p.area.x0, y), at(p.area.x1, y), grid);
  for (double x : p.x_grid) draw->AddLine(at(x, p.area.y0), at(x, p.area.y1), grid);
  if (p.y_lo < 0 && p.y_hi > 0)
    draw->AddLine(at(p.area.x0, p.ToY(0)), at(p.area.x1, p.ToY(0)), ImGui::GetColorU32(ImGuiCol_Border));
  for (const auto* labels : {&p.x_labels, &p.y_labels})
    for (const TickLabel& l : *labels) draw->AddText(at(l.box.x0, l.box.y0), text, l.text.c_str());
}

}  // namespace

void PlotCurves(const char* title, const std::vector<PlotLine>& lines, ImVec2 size, AxisUnit x_unit) {
  ImGui::PushID(title);
  ImGui::TextUnformatted(title);
  ImVec2 pos = ImGui::GetCursorScreenPos();
  if (size.x <= 0) size.x = ImGui::GetContentRegionAvail().x;
  if (size.x < 50) size.x = 50;
  if (size.y < 40) size.y = 40;
  ImGui::InvisibleButton("plot", size);
  bool hovered = ImGui::IsItemHovered();
  ImDrawList* draw = ImGui::GetWindowDrawList();
  ImVec2 end(pos.x + size.x, pos.y + size.y);
  draw->AddRectFilled(pos, end, ImGui::GetColorU32(ImGuiCol_FrameBg));

  const PlotScale scale = ScaleForLines(lines, x_unit);
  if (!scale.has_data) {
    draw->AddText(ImVec2(pos.x + 6, pos.y + 6), ImGui::GetColorU32(ImGuiCol_TextDisabled),
                  "no data yet");
    ImGui::PopID();
    return;
  }
  int drawn = 0;
  for (const PlotLine& l : lines) drawn += l.series != nullptr && !l.series->empty();
  const PlotLayout p = LayOutPlot(scale, size.x, size.y, ImGui::CalcTextSize("0").x,
                                  ImGui::GetFontSize(), /*legend=*/drawn > 1);
  DrawAxes(p, pos, draw);
  if (drawn > 1) DrawLegend(lines, ImVec2(pos.x + static_cast<float>(p.area.x0), pos.y), draw);
  const ImVec2 a(pos.x + static_cast<float>(p.area.x0), pos.y + static_cast<float>(p.area.y0));
  const ImVec2 b(pos.x + static_cast<float>(p.area.x1), pos.y + static_cast<float>(p.area.y1));
  auto to_screen = [&](double x, double y) {
    return ImVec2(pos.x + static_cast<float>(p.ToX(x)), pos.y + static_cast<float>(p.ToY(y)));
  };
  const double x0 = p.x_lo, x1 = p.x_hi;
  std::vector<ImVec2> pts;
  for (const auto& l : lines) {
    if (l.series == nullptr || l.series->empty()) continue;
    const Series& s = *l.series;
    // at most about one point per pixel column
    size_t n = s.x.size();
    size_t stride = std::max<size_t>(1, n / static_cast<size_t>(std::max(1.0f, b.x - a.x)));
    pts.clear();
    for (size_t i = 0; i < n; i += stride)
      if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) pts.push_back(to_screen(s.x[i], s.y[i]));
    if (pts.size() == 1 || x_unit == AxisUnit::kCount)
      for (const ImVec2& q : pts) draw->AddCircleFilled(q, 2.5f, l.rgba);
    if (pts.size() > 1)
      draw->AddPolyline(pts.data(), static_cast<int>(pts.size()), l.rgba, ImDrawFlags_None, 1.5f);
  }

  if (hovered) {
    double mx = x0 + (ImGui::GetIO().MousePos.x - a.x) / (b.x - a.x) * (x1 - x0);
    draw->AddLine(ImVec2(ImGui::GetIO().MousePos.x, a.y), ImVec2(ImGui::GetIO().MousePos.x, b.y),
                  ImGui::GetColorU32(ImGuiCol_TextDisabled));
    ImGui::BeginTooltip();
    for (const auto& l : lines) {
      if (l.series == nullptr || l.series->empty()) continue;
      const Series& s = *l.series;
      auto it = std::lower_bound(s.x.begin(), s.x.end(), mx);
      size_t i = it == s.x.end() ? s.x.size() - 1 : static_cast<size_t>(it - s.x.begin());
      if (i > 0 && std::fabs(s.x[i - 1] - mx) < std::fabs(s.x[i] - mx)) --i;
      ImGui::TextColored(ImGui::ColorConvertU32ToFloat4(l.rgba), "%s: %.5g at %s %.0f", l.label.c_str(),
                         s.y[i], x_unit == AxisUnit::kCount ? "iteration" : "step", s.x[i]);
      draw->AddCircleFilled(to_screen(s.x[i], s.y[i]), 3.5f, l.rgba);
    }
    ImGui::EndTooltip();
  }
  ImGui::PopID();
}

//-----------------------------------------------------------------------------
// [SECTION] main window, tool bar, close dialog
//-----------------------------------------------------------------------------

namespace {

// remembers where the last item (a button) is, under `name`
void MarkButton(WorkbenchState& s, const char* name) {
  const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
  s.buttons[name] = {a.x, a.y, b.x, b.y};
}

// the current window's rectangle, as a button's
void MarkWindow(WorkbenchState& s, const char* name) {
  const ImVec2 a = ImGui::GetWindowPos(), size = ImGui::GetWindowSize();
  s.buttons[name] = {a.x, a.y, a.x + size.x, a.y + size.y};
}

// a text drawn this frame, by name (WindowStateJson)
void MarkText(WorkbenchState& s, const std::string& name, const std::string& text) {
  std::string& shown = s.texts[name];
  if (!shown.empty()) shown += "\n";
  shown += text;
}

void DrawMenuBar(WorkbenchState& s) {
  if (!ImGui::BeginMenuBar()) return;
  if (ImGui::BeginMenu("File")) {
    if (ImGui::MenuItem("New run...")) s.request_tab = Panel::kNewRun;
    if (ImGui::MenuItem("Open run folder...")) s.request_tab = Panel::kNewRun;
    ImGui::Separator();
    if (ImGui::MenuItem("Quit")) {
      if (s.loop_running)
        s.close_requested = true;
      else
        s.quit = true;
    }
    ImGui::EndMenu();
  }
  if (ImGui::BeginMenu("Run")) {
    bool live = s.steerable();
    if (ImGui::MenuItem("Pause", "Space", false, live && !s.run.paused))
      s.Push({ActionType::kPause});
    if (ImGui::MenuItem("Resume", "Space", false, live && s.run.paused))
      s.Push({ActionType::kResume});
    if (ImGui::MenuItem("Cancel run...", nullptr, false, live)) s.cancel_confirm = true;
    ImGui::Separator();
    const CandidateView* c = s.selected_candidate();
    if (ImGui::MenuItem("Export video of selected candidate", "Ctrl+E", false,
                        c != nullptr && !c->episodes.empty())) {
      UiAction a{ActionType::kExportVideo};
      a.iteration = c->iteration;
      a.candidate = c->candidate;
      a.path = s.rollout.export_path;
      s.Push(a);
    }
    ImGui::EndMenu();
  }
  if (ImGui::BeginMenu("View")) {
    for (int i = 0; i < kPanelCount; ++i) {
      Panel p = static_cast<Panel>(i);
      if (ImGui::MenuItem(PanelTitle(p), fmt::format("Ctrl+{}", i + 1).c_str())) s.request_tab = p;
    }
    ImGui::Separator();
    if (ImGui::BeginMenu("Pop out as window")) {
      for (int i = 0; i < kPanelCount; ++i)
        ImGui::MenuItem(PanelTitle(static_cast<Panel>(i)), nullptr, &s.pop_out[i]);
      ImGui::EndMenu();
    }
    ImGui::EndMenu();
  }
  if (ImGui::BeginMenu("Help")) {
    ImGui::MenuItem("Shortcuts and panels", "F1", &s.show_help);
    ImGui::EndMenu();
  }
  ImGui::EndMenuBar();
}

void DrawCloseDialog(WorkbenchState& s) {
  const char* kTitle = "A run is in progress";
  if (s.close_requested && !ImGui::IsPopupOpen(kTitle)) ImGui::OpenPopup(kTitle);
  ImGui::SetNextWindowPos(ImGui::GetMainViewport()->GetCenter(), ImGuiCond_Appearing,
                          ImVec2(0.5f, 0.5f));
  if (ImGui::BeginPopupModal(kTitle, nullptr, ImGuiWindowFlags_AlwaysAutoResize)) {
    if (!s.close_requested && !s.stopping) {
      ImGui::CloseCurrentPopup();
    } else if (s.stopping) {
      ImGui::Text("Stopping at the next safe point (training workers are killed)...");
      ImGui::TextDisabled("The run stays resumable: aro resume %s", s.run.dir.c_str());
    } else {
      ImGui::Text("The loop is still working on %s.", RunName(s).c_str());
      ImGui::TextWrapped(
          "Stop it now and keep it resumable (`aro resume RUN` continues it later), "
          "or go back to the workbench.");
      ImGui::Spacing();
      if (ImGui::Button("Stop and keep resumable")) {
        s.Push({ActionType::kStopAndQuit});
      }
      MarkButton(s, "close_dialog.stop");
      ImGui::SameLine();
      const bool back = ImGui::Button("Back to the workbench");
      MarkButton(s, "close_dialog.back");
      if (back || ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Escape))) {
        s.close_requested = false;
        ImGui::CloseCurrentPopup();
      }
    }
    ImGui::EndPopup();
  }
}

// "Cancel run" asks first: it ends the run, which Pause or Stop would not
void DrawCancelDialog(WorkbenchState& s) {
  const char* kTitle = "Cancel the run?";
  if (s.cancel_confirm && !ImGui::IsPopupOpen(kTitle)) ImGui::OpenPopup(kTitle);
  ImGui::SetNextWindowPos(ImGui::GetMainViewport()->GetCenter(), ImGuiCond_Appearing,
                          ImVec2(0.5f, 0.5f));
  if (ImGui::BeginPopupModal(kTitle, nullptr, ImGuiWindowFlags_AlwaysAutoResize)) {
    if (!s.cancel_confirm || !s.steerable()) {
      s.cancel_confirm = false;
      ImGui::CloseCurrentPopup();
    } else {
      ImGui::Text("The loop ends %s at its next safe point; run.json records it as cancelled.",
                  RunName(s).c_str());
      ImGui::TextDisabled("To stop now and go on later, close the window and choose Stop and keep resumable.");
      ImGui::Spacing();
      if (ImGui::Button("Cancel the run")) {
        s.Push({ActionType::kCancel});
        s.cancel_confirm = false;
        ImGui::CloseCurrentPopup();
      }
      MarkButton(s, "cancel_dialog.confirm");
      ImGui::SameLine();
      const bool keep = ImGui::Button("Keep running");
      MarkButton(s, "cancel_dialog.keep");
      if (keep || ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Escape))) {
        s.cancel_confirm = false;
        ImGui::CloseCurrentPopup();
      }
    }
    ImGui::EndPopup();
  }
}

}  // namespace

namespace {

// "driven by pid N on HOST: following", and what became of the last command
void DrawFollowing(const WorkbenchState& s) {
  const RunLockHolder& d = *s.driver;
  ImGui::TextColored(kBusy, "driven by pid %d on %s: following", d.pid,
                     d.host.empty() ? "?" : d.host.c_str());
  if (ImGui::IsItemHovered())
    ImGui::SetTooltip(
        "%s\nAnother process drives this run. Pause, Resume, Cancel and the edits go to it\n"
        "through RUN/commands.jsonl; it takes them at its next safe point and says so in\n"
        "RUN/events.jsonl (also: aro control RUN status).",
        d.Describe().c_str());
  ImGui::SameLine();
  if (!s.sent.empty()) {
    const SentCommand& last = s.sent.back();
    ImVec4 color = last.state == SentCommand::State::kTaken     ? kGood
                   : last.state == SentCommand::State::kRefused ? kBad
                                                                : kDim;
    ImGui::TextColored(color, "%s", last.Describe().c_str());
    ImGui::SameLine();
  }
}

}  // namespace

void DrawToolbar(WorkbenchState& s) {
  if (s.steerable()) {
    if (s.run.paused) {
      if (ImGui::Button("Resume")) s.Push({ActionType::kResume});
    } else {
      ImGui::BeginDisabled(s.pause_requested);
      if (ImGui::Button(s.pause_requested ? "Pausing..." : "Pause")) s.Push({ActionType::kPause});
      ImGui::EndDisabled();
    }
    MarkButton(s, "toolbar.pause");
    if (ImGui::IsItemHovered())
      ImGui::SetTooltip("Space. The loop pauses at its next safe point; workers are stopped.");
    ImGui::SameLine();
    if (ImGui::Button("Cancel run...")) s.cancel_confirm = true;
    MarkButton(s, "toolbar.cancel");
    ImGui::SameLine();
    if (s.following()) DrawFollowing(s);
  } else if (s.run.loaded) {
    ImGui::TextDisabled(s.live ? "finished" : "read-only");
    if (ImGui::IsItemHovered())
      ImGui::SetTooltip(
          "No process drives this run now. A run another process drives is followed live\n"
          "and steered through its command file; Continue here resumes a stopped one.");
    ImGui::SameLine();
  }
  const CandidateView* c = s.selected_candidate();
  ImGui::BeginDisabled(c == nullptr || c->episodes.empty() ||
                       s.rollout.export_state == JobState::kRunning);
  if (ImGui::Button("Export video")) {
    UiAction a{ActionType::kExportVideo};
    a.iteration = c->iteration;
    a.candidate = c->candidate;
    a.path = s.rollout.export_path;
    s.Push(a);
  }
  ImGui::EndDisabled();
  ImGui::SameLine();
  if (ImGui::Button("Help")) s.show_help = !s.show_help;
  ImGui::SameLine();
  ImGui::TextDisabled("|");
  ImGui::SameLine();
  if (s.run.loaded) {
    ImGui::Text("%s", RunName(s).c_str());
    ImGui::SameLine();
    ImGui::TextColored(StatusColor(s.run.status), "%s", s.run.status_name());
    if (s.run.status == RunStatus::kStopped && !s.loop_running) {
      ImGui::SameLine();
      ImGui::TextDisabled("(resumable: aro resume %s, or New run > Continue here)", s.run.dir.c_str());
    }
    if (!s.run.stage.empty() && s.run.status == RunStatus::kRunning) {
      ImGui::SameLine();
      ImGui::TextColored(kBusy, "iteration %d: %s", s.run.stage_iteration, s.run.stage.c_str());
    }
    if (s.run.paused) {
      ImGui::SameLine();
      ImGui::TextColored(kWarn, "PAUSED");
    }
    // training progress of the selected candidate
    if (c != nullptr && c->progress_total > 0 && c->status == CandidateStatus::kTraining) {
      ImGui::SameLine();
      float f = static_cast<float>(c->progress_step) / static_cast<float>(c->progress_total);
      std::string overlay =
          s.run.paused ? fmt::format("{}/{} steps, paused", c->progress_step, c->progress_total)
                       : fmt::format("{}/{} steps, {:.0f}/s", c->progress_step, c->progress_total, c->steps_per_s);
      ImGui::ProgressBar(std::clamp(f, 0.0f, 1.0f), ImVec2(ImGui::GetFontSize() * 16, 0),
                         overlay.c_str());
      MarkText(s, "toolbar.progress", overlay);
    }
    // where its Slurm job is: waiting in the queue, running, suspended
    if (c != nullptr && !c->job.empty() && c->status == CandidateStatus::kTraining) {
      ImGui::SameLine();
      ImGui::TextColored(c->job_state == "RUNNING" ? kBusy : kWarn, "%s", c->job.c_str());
    }
  } else {
    ImGui::TextDisabled("no run open");
  }
  if (!s.notice.empty()) {
    ImGui::SameLine();
    // the whole notice: on the tool bar when it fits, else wrapped below it
    const float dismiss = ImGui::GetFrameHeight() + ImGui::GetStyle().ItemSpacing.x;
    if (ImGui::CalcTextSize(s.notice.c_str()).x + dismiss > ImGui::GetContentRegionAvail().x) ImGui::NewLine();
    if (ImGui::SmallButton("x##notice")) s.notice.clear();
    if (ImGui::IsItemHovered()) ImGui::SetTooltip("Dismiss this notice");
    ImGui::SameLine();
    ImGui::PushStyleColor(ImGuiCol_Text, kWarn);
    ImGui::TextWrapped("%s", s.notice.c_str());
    ImGui::PopStyleColor();
  }
}

void DrawPanel(Panel panel, WorkbenchState& s) {
  switch (panel) {
    case Panel::kNewRun:
      DrawNewRunPanel(s);
      break;
    case Panel::kPrompts:
      DrawPromptsPanel(s);
      break;
    case Panel::kCode:
      DrawCodePanel(s);
      break;
    case Panel::kTraining:
      DrawTrainingPanel(s);
      break;
    case Panel::kRollout:
      DrawRolloutPanel(s);
      break;
    case Panel::kVerdict:
      DrawVerdictPanel(s);
      break;
    case Panel::kLog:
      DrawLogPanel(s);
      break;
    case Panel::kCount:
      break;
  }
}

void ShowWorkbench(WorkbenchState& s) {
  s.buttons.clear();
  s.texts.clear();
  const ImGuiViewport* vp = ImGui::GetMainViewport();
  ImGui::SetNextWindowPos(vp->WorkPos);
  ImGui::SetNextWindowSize(vp->WorkSize);
  ImGuiWindowFlags flags = ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove |
                           ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_MenuBar |
                           ImGuiWindowFlags_NoBringToFrontOnFocus;
  ImGui::PushStyleVar(ImGuiStyleVar_WindowRounding, 0.0f);
  ImGui::Begin("ARO Workbench", nullptr, flags);
  ImGui::PopStyleVar();
  DrawMenuBar(s);
  DrawToolbar(s);
  ImGui::Separator();

  // Iterations on the left, a splitter, the tabs on the right
  float avail = ImGui::GetContentRegionAvail().x;
  if (s.left_width <= 0) s.left_width = std::max(ImGui::GetFontSize() * 19.0f, avail * 0.24f);
  s.left_width = std::clamp(s.left_width, 120.0f, std::max(120.0f, avail - 300.0f));
  ImGui::BeginChild("iterations_pane", ImVec2(s.left_width, 0), true);
  DrawIterationsPanel(s);
  ImGui::EndChild();
  ImGui::SameLine(0, 0);
  ImGui::InvisibleButton("splitter",
                         ImVec2(6.0f, std::max(1.0f, ImGui::GetContentRegionAvail().y)));
  if (ImGui::IsItemHovered() || ImGui::IsItemActive())
    ImGui::SetMouseCursor(ImGuiMouseCursor_ResizeEW);
  if (ImGui::IsItemActive()) s.left_width += ImGui::GetIO().MouseDelta.x;
  ImGui::SameLine(0, 0);
  ImGui::BeginChild("panels_pane", ImVec2(0, 0), false);
  if (ImGui::BeginTabBar("panels")) {
    for (int i = 0; i < kPanelCount; ++i) {
      Panel p = static_cast<Panel>(i);
      ImGuiTabItemFlags tf = s.request_tab == p ? ImGuiTabItemFlags_SetSelected : 0;
      if (ImGui::BeginTabItem(PanelTitle(p), nullptr, tf)) {
        s.tab = p;
        ImGui::BeginChild("panel_body", ImVec2(0, 0), false);
        DrawPanel(p, s);
        ImGui::EndChild();
        ImGui::EndTabItem();
      }
    }
    ImGui::EndTabBar();
  }
  if (s.request_tab == s.tab) s.request_tab = Panel::kCount;
  ImGui::EndChild();
  DrawCloseDialog(s);
  DrawCancelDialog(s);
  ImGui::End();

  // while the quit dialog is up no other window may appear: ImGui 1.86
  // asserts when a window is created behind a modal opened elsewhere
  if (s.close_requested) return;
  for (int i = 0; i < kPanelCount; ++i)
    if (s.pop_out[i]) ShowPanelWindow(static_cast<Panel>(i), s, &s.pop_out[i]);
  if (s.show_help) ShowHelpWindow(s, &s.show_help);
}

//-----------------------------------------------------------------------------
// [SECTION] New run
//-----------------------------------------------------------------------------

namespace {

// the registry robot the form points at (the list is not empty)
const std::string& SelectedRobot(const NewRunForm& f) {
  return f.robots[std::clamp(f.robot_index, 0, (int)f.robots.size() - 1)];
}

void DrawRobotAndTask(WorkbenchState& s) {
  NewRunForm& f = s.new_run;
  ImGui::TextUnformatted("Robot");
  if (ImGui::RadioButton("registry", !f.use_file)) f.use_file = false;
  ImGui::SameLine();
  if (ImGui::RadioButton("MJCF file", f.use_file)) f.use_file = true;
  if (!f.use_file) {
    const char* preview = f.robots.empty() ? "(no robots)" : SelectedRobot(f).c_str();
    if (ImGui::BeginCombo("robot", preview)) {
      for (int i = 0; i < static_cast<int>(f.robots.size()); ++i)
        if (ImGui::Selectable(f.robots[i].c_str(), i == f.robot_index)) f.robot_index = i;
      ImGui::EndCombo();
    }
  } else {
    ImGui::InputTextWithHint("MJCF path", "/path/to/robot.xml", &f.mjcf_path);
  }
  ImGui::Spacing();
  ImGui::TextUnformatted("Task");
  ImGui::InputTextMultiline("##task", &f.config.task, ImVec2(0, ImGui::GetTextLineHeight() * 3.5f));
  MarkButton(s, "new_run.task");
}

void DrawLlmProvider(LlmSettings& llm) {
  if (!ImGui::CollapsingHeader("LLM provider", ImGuiTreeNodeFlags_DefaultOpen)) return;
  const char* providers[] = {"rules", "openai", "replay"};
  int current = 0;
  for (int i = 0; i < 3; ++i)
    if (llm.provider == providers[i]) current = i;
  if (ImGui::Combo("provider", &current, providers, 3)) llm.provider = providers[current];
  HelpMarker(
      "rules: offline, deterministic templates (no network). openai: any OpenAI-compatible "
      "endpoint. replay: serve the replies of a recorded transcript.jsonl again.");
  if (llm.provider == "openai") {
    ImGui::InputText("base URL", &llm.base_url);
    ImGui::InputText("model", &llm.model);
    ImGui::InputText("API key variable", &llm.api_key_env);
    HelpMarker(
        "The name of the environment variable that holds the key; the key itself is never "
        "stored.");
    float t = static_cast<float>(llm.temperature);
    if (ImGui::SliderFloat("temperature", &t, 0.0f, 2.0f, "%.2f")) llm.temperature = t;
    ImGui::InputInt("max tokens", &llm.max_tokens);
  } else if (llm.provider == "replay") {
    ImGui::InputTextWithHint("transcript", "RUN/transcript.jsonl", &llm.transcript);
  }
}

// An env-step count of the config (long long), with +/- steps.
void InputSteps(const char* label, long long* steps, long long small, long long big) {
  static_assert(sizeof(long long) == 8);
  ImGui::InputScalar(label, ImGuiDataType_S64, steps, &small, &big);
}

void DrawBudgets(RunConfig& c) {
  if (!ImGui::CollapsingHeader("Budgets", ImGuiTreeNodeFlags_DefaultOpen)) return;
  ImGui::InputInt("iterations", &c.iterations);
  InputSteps("env steps per candidate", &c.steps, 1000, 10000);
  ImGui::InputInt("candidates per iteration", &c.candidates);
  ImGui::InputInt("training jobs at once", &c.jobs);
  ImGui::InputInt("evaluation episodes", &c.eval_episodes);
  c.iterations = std::clamp(c.iterations, 1, 50);
  c.steps = std::clamp(c.steps, 100LL, 100000000LL);
  c.candidates = std::clamp(c.candidates, 1, 16);
  c.jobs = std::clamp(c.jobs, 1, 16);
  c.eval_episodes = std::clamp(c.eval_episodes, 1, 50);
}

// A [0, 1] share of the config (double) as a slider.
void SliderShare(const char* label, double* value) {
  const double lo = 0, hi = 1;
  ImGui::SliderScalar(label, ImGuiDataType_Double, value, &lo, &hi, "%.2f");
}

// the loop's schedule: short labels, the whole meaning on hover
void DrawSchedule(RunConfig& c) {
  if (!ImGui::CollapsingHeader("Schedule")) return;
  auto explain = [](const char* text) {
    if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s", text);
  };
  bool warm = c.warm_start == WarmStartMode::kBest;
  if (ImGui::Checkbox("warm starts", &warm))
    c.warm_start = warm ? WarmStartMode::kBest : WarmStartMode::kNone;
  explain("From the second iteration on, start candidates from the best agent so far with its "
          "replay buffer relabeled under their reward (aro run --warm-start best|none)");
  ImGui::BeginDisabled(!warm);
  InputSteps("refine steps", &c.refine_steps, 1000, 10000);
  explain("Env steps of a warm-started candidate; 0: a third of the env steps (--refine-steps)");
  ImGui::InputInt("fresh candidates", &c.fresh_candidates);
  explain("Of each iteration's candidates, this many train from scratch with the full budget "
          "(--fresh-candidates)");
  ImGui::EndDisabled();
  ImGui::InputInt("stop after successes", &c.stop_after_successes);
  explain("Stop a candidate once every episode of this many evaluations in a row did the task; "
          "0: never (--stop-after-successes)");
  SliderShare("cut patience", &c.cut_patience);
  explain("Cut a candidate whose task_score has not improved for this share of its budget while "
          "another leads it by the cut margin; 0: never (--cut-patience)");
  SliderShare("cut margin", &c.cut_margin);
  explain("The task_score lead that counts as clearly ahead (--cut-margin)");
  c.refine_steps = std::clamp(c.refine_steps, 0LL, 100000000LL);
  c.fresh_candidates = std::clamp(c.fresh_candidates, 0, c.candidates);
  c.stop_after_successes = std::clamp(c.stop_after_successes, 0, 1000);
}

void DrawStartButton(WorkbenchState& s) {
  const NewRunForm& f = s.new_run;
  bool robot_ok = f.use_file ? !f.mjcf_path.empty() : !f.robots.empty();
  ImGui::BeginDisabled(s.loop_running || !robot_ok || f.config.task.empty() || f.run_dir.empty());
  if (ImGui::Button("Start run")) {
    UiAction a{ActionType::kStartRun};
    a.config = f.config;
    a.config.robot = f.use_file ? f.mjcf_path : SelectedRobot(f);
    a.llm = f.llm;
    a.path = f.run_dir;
    s.Push(a);
  }
  ImGui::EndDisabled();
  if (s.loop_running) {
    ImGui::SameLine();
    ImGui::TextDisabled("a run is in progress in this window");
  }
}

void DrawOpenRun(WorkbenchState& s, float label_w) {
  NewRunForm& f = s.new_run;
  ImGui::TextUnformatted("Open a run folder");
  ImGui::PushItemWidth(std::max(200.0f, ImGui::GetContentRegionAvail().x - label_w));
  ImGui::InputTextWithHint("##open", "RUN folder (holds run.json)", &f.open_dir);
  MarkButton(s, "new_run.open_path");
  ImGui::PopItemWidth();
  ImGui::BeginDisabled(f.open_dir.empty());
  if (ImGui::Button("Open")) {
    UiAction a{ActionType::kOpenRun};
    a.path = f.open_dir;
    s.Push(a);
  }
  MarkButton(s, "new_run.open");
  ImGui::SameLine();
  ImGui::BeginDisabled(s.loop_running);
  if (ImGui::Button("Continue here")) {
    UiAction a{ActionType::kContinueRun};
    a.path = f.open_dir;
    s.Push(a);
  }
  ImGui::EndDisabled();
  ImGui::EndDisabled();
  HelpMarker(
      "Open: shows the folder (a finished run read-only; a run a batch process is writing is "
      "followed "
      "live). Continue here: resumes a stopped run in this window, with pause, edits and "
      "overrides.");
}

}  // namespace

void DrawNewRunPanel(WorkbenchState& s) {
  ImGui::TextDisabled(
      "Start a run in this window: the loop runs in a background job and every panel follows it.");
  ImGui::Separator();
  const float label_w = ImGui::GetFontSize() * 14;
  ImGui::PushItemWidth(std::max(200.0f, ImGui::GetContentRegionAvail().x - label_w));
  DrawRobotAndTask(s);
  DrawLlmProvider(s.new_run.llm);
  DrawBudgets(s.new_run.config);
  DrawSchedule(s.new_run.config);
  ImGui::InputText("run folder", &s.new_run.run_dir);
  ImGui::PopItemWidth();
  DrawStartButton(s);
  ImGui::Spacing();
  ImGui::Separator();
  DrawOpenRun(s, label_w);
}

//-----------------------------------------------------------------------------
// [SECTION] Iterations
//-----------------------------------------------------------------------------

void DrawIterationsPanel(WorkbenchState& s) {
  ImGui::TextUnformatted("Iterations");
  ImGui::Separator();
  if (NoRun(s)) return;
  const RunView& run = s.run;
  ImGui::TextColored(kDim, "%s", RunName(s).c_str());
  WrappedText(run.task);
  ImGui::Text("%s", run.config.robot.c_str());
  ImGui::SameLine();
  ImGui::TextColored(StatusColor(run.status), "%s", run.status_name());
  ImGui::TextDisabled("%d iter x %d cand x %lld steps", run.config.iterations,
                      run.config.candidates, run.config.steps);
  ImGui::TextDisabled("tokens %d in / %d out", run.prompt_tokens, run.completion_tokens);
  if (!run.message.empty()) {
    ImGui::PushStyleColor(ImGuiCol_Text, kBad);
    WrappedText(run.message.size() > 400 ? run.message.substr(0, 400) + "..." : run.message);
    ImGui::PopStyleColor();
  }
  ImGui::Checkbox("Follow latest", &s.follow_latest);
  ImGui::Separator();
  if (run.iterations.empty()) ImGui::TextDisabled("no iteration yet");
  for (const IterationView& it : run.iterations) {
    ImGui::PushID(it.index);
    std::string verdict = "pending";
    ImVec4 color = kDim;
    if (it.verdict) {
      bool sat = it.verdict->satisfied;
      verdict = sat ? "satisfied" : "not satisfied";
      if (it.verdict->overridden) verdict += " (overridden)";
      color = sat ? kGood : kWarn;
    } else if (!it.stage.empty() && s.run.status == RunStatus::kRunning) {
      verdict = it.stage;
      color = kBusy;
    }
    ImGui::SetNextItemOpen(true, ImGuiCond_Once);
    bool open = ImGui::TreeNode("iter", "Iteration %d", it.index);
    ImGui::SameLine();
    ImGui::TextColored(color, "%s", verdict.c_str());
    MarkText(s, fmt::format("tree.iter{}", it.index), verdict);
    if (open) {
      if (ImGui::BeginTable("cands", 3,
                            ImGuiTableFlags_RowBg | ImGuiTableFlags_SizingStretchProp)) {
        for (const CandidateView& c : it.candidates) {
          ImGui::TableNextRow();
          ImGui::TableNextColumn();
          bool selected = s.sel_iteration == it.index && s.sel_candidate == c.candidate;
          const std::string label = CandidateLabel(s.run, it.index, c.candidate);
          if (ImGui::Selectable(label.c_str(), selected, ImGuiSelectableFlags_SpanAllColumns)) {
            s.sel_iteration = it.index;
            s.sel_candidate = c.candidate;
            s.follow_latest = false;
          }
          MarkButton(s, fmt::format("tree.iter{}.cand{}", it.index, c.candidate).c_str());
          MarkText(s, fmt::format("tree.iter{}.cand{}", it.index, c.candidate), label.substr(0, label.find("##")));
          if (ImGui::IsItemHovered() && !c.reason.empty()) {
            ImGui::BeginTooltip();
            ImGui::PushTextWrapPos(ImGui::GetFontSize() * 35);
            ImGui::TextUnformatted(c.reason.c_str());
            ImGui::PopTextWrapPos();
            ImGui::EndTooltip();
          }
          ImGui::TableNextColumn();
          // with no process driving the run, what was training when it
          // stopped is interrupted (resume trains it on from its checkpoint)
          const CandidateStatus shown = c.status == CandidateStatus::kTraining && s.run.status != RunStatus::kRunning
                                            ? CandidateStatus::kInterrupted
                                            : c.status;
          ImGui::TextColored(StatusColor(shown), "%s", CandidateStatusName(shown));
          if (shown == CandidateStatus::kTraining && !c.job_state.empty() && c.job_state != "RUNNING") {
            ImGui::SameLine();
            ImGui::TextColored(kWarn, "(%s)", c.job_state.c_str());
          }
          ImGui::TableNextColumn();
          if (c.score >= 0)
            ImGui::Text("%.3f", c.score);
          else if (c.status == CandidateStatus::kTraining && c.progress_total > 0)
            ImGui::Text("%lld%%", 100 * c.progress_step / std::max(1LL, c.progress_total));
          else
            ImGui::TextDisabled("-");
        }
        ImGui::EndTable();
      }
      ImGui::TreePop();
    }
    ImGui::PopID();
  }
}

//-----------------------------------------------------------------------------
// [SECTION] Prompts
//-----------------------------------------------------------------------------

void DrawPromptsPanel(WorkbenchState& s) {
  if (NoRun(s)) return;
  const RunView& run = s.run;
  std::vector<int> entries;
  for (int i = 0; i < static_cast<int>(run.transcript.size()); ++i)
    if (run.transcript[i].tag.iteration == s.sel_iteration) entries.push_back(i);
  std::vector<int> streams;
  for (int i = 0; i < static_cast<int>(run.streams.size()); ++i)
    if (run.streams[i].iteration == s.sel_iteration || run.streams[i].iteration < 0)
      streams.push_back(i);
  int prompt_tokens = 0, completion_tokens = 0;
  for (int i : entries) {
    prompt_tokens += run.transcript[i].prompt_tokens;
    completion_tokens += run.transcript[i].completion_tokens;
  }
  ImGui::Text("Iteration %d: %d exchanges, %d prompt + %d completion tokens", s.sel_iteration,
              static_cast<int>(entries.size()), prompt_tokens, completion_tokens);
  // -1: the latest (a stream if one is in flight)
  int selected = s.prompt_index;
  bool selected_valid = std::find(entries.begin(), entries.end(), selected) != entries.end() ||
                        (selected <= -2 && -selected - 2 < static_cast<int>(run.streams.size()));
  if (!selected_valid)
    selected = !streams.empty() ? -2 - streams.back() : (entries.empty() ? -1 : entries.back());

  ImGui::BeginChild("prompt_list", ImVec2(ImGui::GetFontSize() * 15, 0), true);
  for (int k : streams) {
    const LiveStream& st = run.streams[k];
    std::string label = fmt::format("{} c{} (streaming)##s{}", st.module, st.candidate, k);
    ImGui::PushStyleColor(ImGuiCol_Text, kBusy);
    if (ImGui::Selectable(label.c_str(), selected == -2 - k)) s.prompt_index = -2 - k;
    ImGui::PopStyleColor();
  }
  for (int i : entries) {
    const TranscriptEntry& e = run.transcript[i];
    std::string label = fmt::format("{} c{} a{} t{}##e{}", LlmModuleName(e.tag.module),
                                    e.tag.candidate, e.tag.attempt, e.tag.turn, i);
    if (!e.error.empty()) ImGui::PushStyleColor(ImGuiCol_Text, kBad);
    if (ImGui::Selectable(label.c_str(), selected == i)) s.prompt_index = i;
    if (!e.error.empty()) ImGui::PopStyleColor();
    ImGui::SameLine();
    ImGui::TextDisabled("%d/%d", e.prompt_tokens, e.completion_tokens);
  }
  if (entries.empty() && streams.empty()) ImGui::TextDisabled("no LLM exchange yet");
  ImGui::EndChild();
  ImGui::SameLine();
  ImGui::BeginChild("prompt_body", ImVec2(0, 0), true);
  if (selected <= -2) {
    const LiveStream& st = run.streams[-selected - 2];
    ImGui::TextColored(kBusy, "%s, iteration %d candidate %d: the reply is streaming in",
                       st.module.c_str(), st.iteration, st.candidate);
    ImGui::Separator();
    PushMono(s);
    WrappedText(st.text + "_");
    PopMono(s);
    if (ImGui::GetScrollY() >= ImGui::GetScrollMaxY() - 20) ImGui::SetScrollHereY(1.0f);
  } else if (selected >= 0 && selected < static_cast<int>(run.transcript.size())) {
    const TranscriptEntry& e = run.transcript[selected];
    ImGui::Text("%s  %s/%s  %.1f s  %d prompt + %d completion tokens", DescribeTag(e.tag).c_str(),
                e.provider.c_str(), e.model.c_str(), e.latency_s, e.prompt_tokens,
                e.completion_tokens);
    if (!e.error.empty()) ImGui::TextColored(kBad, "error: %s", e.error.c_str());
    ImGui::Separator();
    int m = 0;
    for (const auto& msg : e.messages) {
      std::string role = msg.value("role", "?");
      std::string content = msg.contains("content") && msg["content"].is_string()
                                ? msg["content"].get<std::string>()
                                : msg.dump(2);
      std::string header = fmt::format("{} ({} chars)##m{}", role, content.size(), m++);
      if (ImGui::CollapsingHeader(header.c_str(),
                                  role == "system" ? 0 : ImGuiTreeNodeFlags_DefaultOpen)) {
        PushMono(s);
        WrappedText(content);
        PopMono(s);
        MarkText(s, "prompts.messages", content);
        if (msg.contains("images"))
          ImGui::TextDisabled("%d image(s) attached", static_cast<int>(msg["images"].size()));
      }
    }
    if (ImGui::CollapsingHeader("reply##reply", ImGuiTreeNodeFlags_DefaultOpen)) {
      PushMono(s);
      WrappedText(e.reply.empty() ? std::string("(no reply)") : e.reply);
      PopMono(s);
      MarkText(s, "prompts.reply", e.reply);
    }
  }
  ImGui::EndChild();
}

//-----------------------------------------------------------------------------
// [SECTION] Code
//-----------------------------------------------------------------------------

namespace {

// code with line numbers and the notes under their lines
void CodeView(const WorkbenchState& s, const std::string& code,
              const std::vector<CodeNote>& notes, std::string* drawn_notes = nullptr) {
  auto note = [drawn_notes](const ImVec4& color, const std::string& text) {
    ImGui::TextColored(color, "%s", text.c_str());
    if (drawn_notes != nullptr) *drawn_notes += text + "\n";
  };
  PushMono(s);
  std::vector<std::string> lines = SplitLines(code);
  std::map<int, std::vector<const CodeNote*>> by_line;
  for (const auto& n : notes) by_line[n.line].push_back(&n);
  for (const CodeNote* n : by_line[0])
    note(n->severity == "warning" ? kWarn : kBad, n->severity + ": " + n->message);
  for (int i = 0; i < static_cast<int>(lines.size()); ++i) {
    auto found = by_line.find(i + 1);
    bool marked = found != by_line.end();
    ImGui::TextColored(marked ? kBad : kDim, "%4d", i + 1);
    ImGui::SameLine();
    ImGui::TextUnformatted(lines[i].c_str());
    if (marked)
      for (const CodeNote* n : found->second)
        note(n->severity == "warning" ? kWarn : kBad, "     ^ " + n->severity + ": " + n->message);
  }
  // notes past the end (e.g. the compiler's view of an edited file)
  for (auto& [line, ns] : by_line)
    if (line > static_cast<int>(lines.size()))
      for (const CodeNote* n : ns) note(kBad, fmt::format("line {}: {}", line, n->message));
  PopMono(s);
}

void DiffView(const WorkbenchState& s, const std::vector<DiffLine>& diff) {
  PushMono(s);
  for (const DiffLine& d : diff) {
    char old_no[16] = "    ", new_no[16] = "    ";
    if (d.old_line > 0) std::snprintf(old_no, sizeof(old_no), "%4d", d.old_line);
    if (d.new_line > 0) std::snprintf(new_no, sizeof(new_no), "%4d", d.new_line);
    ImVec4 color = d.kind == DiffLine::kAdded     ? kGood
                   : d.kind == DiffLine::kRemoved ? kBad
                                                  : ImGui::GetStyleColorVec4(ImGuiCol_Text);
    const char* sign = d.kind == DiffLine::kAdded ? "+" : d.kind == DiffLine::kRemoved ? "-" : " ";
    ImGui::TextColored(kDim, "%s %s", old_no, new_no);
    ImGui::SameLine();
    ImGui::TextColored(color, "%s %s", sign, d.text.c_str());
  }
  PopMono(s);
}

// a long message, cut to its first 600 characters and wrapped
void WrappedMessage(const std::string& text, const ImVec4& color) {
  ImGui::PushStyleColor(ImGuiCol_Text, color);
  WrappedText(text.size() > 600 ? text.substr(0, 600) + "..." : text);
  ImGui::PopStyleColor();
}

// the candidate's status line and the Reward / Evaluation / Environment tabs
void DrawCodeHeader(const CandidateView& c, CodeEditorState& code) {
  ImGui::Text("Iteration %d, candidate %d", c.iteration, c.candidate);
  ImGui::SameLine();
  ImGui::TextColored(StatusColor(c.status), "%s",
                     CandidateStatusName(c.status));
  ImGui::SameLine();
  ImGui::TextDisabled("%d RFG attempt(s)", c.attempts);
  const char* tabs[] = {"Reward", "Evaluation", "Environment description"};
  for (int i = 0; i < 3; ++i) {
    if (i > 0) ImGui::SameLine();
    if (ImGui::RadioButton(tabs[i], code.tab == i)) code.tab = i;
  }
  ImGui::Separator();
}

void DrawEvaluationCode(const WorkbenchState& s, const IterationView* it) {
  ImGui::BeginChild("eval_code", ImVec2(0, 0), true, ImGuiWindowFlags_HorizontalScrollbar);
  if (it == nullptr || it->eval_code.empty())
    ImGui::TextDisabled("no evaluation code for this iteration yet");
  else
    CodeView(s, it->eval_code, it->eval_notes);
  ImGui::EndChild();
}

void DrawEnvDescription(const IterationView* it) {
  ImGui::BeginChild("env_description", ImVec2(0, 0), true);
  if (it == nullptr || it->env_description.empty())
    ImGui::TextDisabled("no environment description yet");
  else
    WrappedText(it->env_description);
  ImGui::EndChild();
}

// the reward's diff against `prev`, recomputed only when either code changed
void DrawRewardDiff(const WorkbenchState& s, const CandidateView& prev, const CandidateView& c,
                    CodeEditorState& code) {
  std::string key = fmt::format("{}:{}|{}:{}|{}|{}", prev.iteration, prev.candidate, c.iteration,
                                c.candidate, std::hash<std::string>()(prev.reward_code),
                                std::hash<std::string>()(c.reward_code));
  if (key != code.diff_key) {
    code.diff_key = key;
    code.diff = LineDiff(prev.reward_code, c.reward_code);
  }
  ImGui::TextDisabled("- iteration %d candidate %d    + iteration %d candidate %d", prev.iteration,
                      prev.candidate, c.iteration, c.candidate);
  DiffView(s, code.diff);
}

// the reward read-only: as code with its notes, or as a diff
void DrawRewardView(WorkbenchState& s, const CandidateView& c) {
  CodeEditorState& code = s.code;
  const CandidateView* prev = PreviousCandidate(s, c);
  ImGui::BeginDisabled(prev == nullptr);
  ImGui::Checkbox("Diff against the previous iteration", &code.show_diff);
  ImGui::EndDisabled();
  if (prev == nullptr && ImGui::IsItemHovered())
    ImGui::SetTooltip("no earlier iteration with reward code");
  ImGui::SameLine();
  ImGui::BeginDisabled(c.reward_code.empty());
  const bool edit = ImGui::Button("Edit");
  MarkButton(s, "code.edit");
  if (edit) {
    code.editing = true;
    code.text = c.reward_code;
    code.origin_iteration = c.iteration;
    code.origin_candidate = c.candidate;
    code.notice.clear();
  }
  ImGui::EndDisabled();
  ImGui::SameLine();
  ImGui::TextDisabled("%s", c.reward_origin.c_str());
  if (!c.check_message.empty() && !c.check_ok) {
    WrappedMessage(c.check_message, kBad);
    MarkText(s, "code.check_message", c.check_message);
  }
  ImGui::BeginChild("reward_code", ImVec2(0, 0), true, ImGuiWindowFlags_HorizontalScrollbar);
  if (c.reward_code.empty())
    ImGui::TextDisabled("no reward code yet");
  else if (code.show_diff && prev != nullptr)
    DrawRewardDiff(s, *prev, c, code);
  else {
    std::string drawn;
    CodeView(s, c.reward_code, c.notes, &drawn);
    if (!drawn.empty()) MarkText(s, "code.notes", drawn.substr(0, drawn.size() - 1));
  }
  ImGui::EndChild();
}

// Check, Train, Revert and Close, then what the last check said
void DrawEditorButtons(WorkbenchState& s, const CandidateView& c) {
  CodeEditorState& code = s.code;
  bool checking = code.check_state == JobState::kRunning;
  ImGui::BeginDisabled(checking);
  if (ImGui::Button("Check (Ctrl+R)")) {
    UiAction a{ActionType::kCheckReward};
    a.text = code.text;
    s.Push(a);
  }
  MarkButton(s, "code.check");
  ImGui::EndDisabled();
  ImGui::SameLine();
  ImGui::BeginDisabled(!s.steerable());
  if (ImGui::Button("Train as next candidate")) {
    UiAction a{ActionType::kTrainReward};
    a.text = code.text;
    s.Push(a);
  }
  MarkButton(s, "code.train");
  ImGui::EndDisabled();
  if (!s.steerable() && ImGui::IsItemHovered(ImGuiHoveredFlags_AllowWhenDisabled))
    ImGui::SetTooltip("needs a loop: a run started or continued here, or one another process drives");
  ImGui::SameLine();
  if (ImGui::Button("Revert")) code.text = c.reward_code;
  ImGui::SameLine();
  if (ImGui::Button("Close editor")) code.editing = false;
  ImGui::SameLine();
  ImGui::TextDisabled("editing iteration %d candidate %d", code.origin_iteration,
                      code.origin_candidate);
  if (!code.check_summary.empty()) WrappedMessage(code.check_summary, JobColor(code.check_state));
  if (!code.notice.empty()) {
    ImGui::TextColored(kWarn, "%s", code.notice.c_str());
    MarkText(s, "code.notice", code.notice);
  }
}

// the last check's notes, each with the edited line it points at
}  // namespace

int ShownState(const RolloutState& r, int cursor_state) {
  const int states = static_cast<int>(r.episode.qpos.size());
  if (r.frame.id == nullptr || r.frame_state < 0 || states == 0) return cursor_state;
  return std::min(r.frame_state, states - 1);
}

std::vector<std::vector<std::string>> RewardTermRows(const RewardTermHistory& terms) {
  std::vector<std::vector<std::string>> rows(1);
  rows[0].push_back("term (mean per episode) at step");
  for (long long step : terms.checkpoints) rows[0].push_back(std::to_string(step));
  for (const auto& [name, values] : terms.terms) {
    std::vector<std::string> row = {name};
    for (size_t i = 0; i < terms.checkpoints.size(); ++i)
      row.push_back(i < values.size() ? fmt::format("{:.4g}", values[i]) : "-");
    rows.push_back(std::move(row));
  }
  return rows;
}

std::string CandidateLabel(const RunView& run, int iteration, int candidate) {
  const bool best = run.best_iteration == iteration && run.best_candidate == candidate;
  return fmt::format("cand {}{}##{}", candidate, best ? "  best" : "", candidate);
}

VisibleLines LinesInView(float scroll_y, float line_h, float height, int total) {
  VisibleLines v;
  if (total <= 0 || line_h <= 0) return v;
  v.first = std::clamp(static_cast<int>(scroll_y / line_h) + 1, 1, total);
  v.last = std::clamp(static_cast<int>((scroll_y + height) / line_h) + 1, v.first, total);
  v.offset_y = ImGui::GetStyle().FramePadding.y + (v.first - 1) * line_h - scroll_y;
  return v;
}

namespace {

// the notes' wrapped messages and source lines with the strip's padding, up
// to a third of what is left (more scrolls)
float CheckNotesHeight(const WorkbenchState& s) {
  const CodeEditorState& code = s.code;
  if (code.check_notes.empty()) return 0.0f;
  const ImGuiStyle& style = ImGui::GetStyle();
  const float wrap = ImGui::GetContentRegionAvail().x - 2 * style.WindowPadding.x - style.ScrollbarSize;
  const int lines = static_cast<int>(SplitLines(code.text).size());
  float h = 2 * style.WindowPadding.y;
  for (const CodeNote& n : code.check_notes) {
    const std::string text = fmt::format("line {} {}: {}", n.line, n.severity, n.message);
    h += ImGui::CalcTextSize(text.c_str(), nullptr, false, wrap).y + style.ItemSpacing.y;
    if (n.line > 0 && n.line <= lines) h += ImGui::GetTextLineHeightWithSpacing();
  }
  return std::min(h, std::max(3 * ImGui::GetTextLineHeightWithSpacing(), ImGui::GetContentRegionAvail().y / 3));
}

void DrawCheckNotes(WorkbenchState& s) {
  const CodeEditorState& code = s.code;
  ImGui::BeginChild("check_notes", ImVec2(0, 0), true);
  MarkWindow(s, "editor.check_notes");
  std::vector<std::string> lines = SplitLines(code.text);
  for (const CodeNote& n : code.check_notes) {
    // the whole message, wrapped: a compiler's are long
    const std::string text = fmt::format("line {} {}: {}", n.line, n.severity, n.message);
    ImGui::PushStyleColor(ImGuiCol_Text, n.severity == "warning" ? kWarn : kBad);
    ImGui::TextWrapped("%s", text.c_str());
    ImGui::PopStyleColor();
    MarkText(s, "editor.check_notes", text);
    if (n.line > 0 && n.line <= static_cast<int>(lines.size())) {
      PushMono(s);
      ImGui::TextDisabled("    %4d | %s", n.line, lines[n.line - 1].c_str());
      PopMono(s);
    }
  }
  // the strip is sized to its notes: with a few, nothing is cut off
  if (ImGui::GetScrollMaxY() > 0) MarkText(s, "editor.check_notes_scroll", "scrolls");
  ImGui::EndChild();
}

void DrawRewardEditor(WorkbenchState& s, const CandidateView& c) {
  CodeEditorState& code = s.code;
  DrawEditorButtons(s, c);
  const float notes_h = CheckNotesHeight(s);
  PushMono(s);
  const int total = static_cast<int>(SplitLines(code.text).size());
  const float gutter = ImGui::CalcTextSize(std::to_string(std::max(total, 99)).c_str()).x +
                       2 * ImGui::GetStyle().FramePadding.x;
  const ImVec2 start = ImGui::GetCursorScreenPos();
  ImGui::SetCursorScreenPos(ImVec2(start.x + gutter, start.y));
  ImGui::InputTextMultiline(
      "##reward_editor", &code.text,
      ImVec2(-1, std::max(100.0f, ImGui::GetContentRegionAvail().y - notes_h)),
      ImGuiInputTextFlags_AllowTabInput);
  MarkButton(s, "code.editor");
  // the multiline field scrolls in a child window of its own, the last one
  // this window made
  const ImGuiWindow* field = ImGui::GetCurrentWindow()->DC.ChildWindows.empty()
                                 ? nullptr
                                 : ImGui::GetCurrentWindow()->DC.ChildWindows.back();
  const float height = ImGui::GetItemRectSize().y - 2 * ImGui::GetStyle().FramePadding.y;
  const VisibleLines shown = LinesInView(field != nullptr ? field->Scroll.y : 0, ImGui::GetTextLineHeight(),
                                         height, total);
  ImDrawList* draw = ImGui::GetWindowDrawList();
  draw->PushClipRect(start, ImVec2(start.x + gutter, start.y + ImGui::GetItemRectSize().y), true);
  for (int line = shown.first; line <= shown.last; ++line) {
    bool noted = false;
    for (const CodeNote& n : code.check_notes) noted = noted || n.line == line;
    const std::string number = std::to_string(line);
    const float x = start.x + gutter - ImGui::GetStyle().FramePadding.x - ImGui::CalcTextSize(number.c_str()).x;
    draw->AddText(ImVec2(x, start.y + shown.offset_y + (line - shown.first) * ImGui::GetTextLineHeight()),
                  ImGui::GetColorU32(noted ? kBad : ImGui::GetStyleColorVec4(ImGuiCol_TextDisabled)),
                  number.c_str());
  }
  draw->PopClipRect();
  MarkText(s, "editor.lines", fmt::format("{}-{}", shown.first, shown.last));
  PopMono(s);
  if (!code.check_notes.empty()) DrawCheckNotes(s);
}

}  // namespace

void DrawCodePanel(WorkbenchState& s) {
  if (NoRun(s)) return;
  const CandidateView* c = NoCandidate(s);
  if (c == nullptr) return;
  DrawCodeHeader(*c, s.code);
  if (s.code.tab == 1)
    DrawEvaluationCode(s, s.selected_iteration());
  else if (s.code.tab == 2)
    DrawEnvDescription(s.selected_iteration());
  else if (!s.code.editing)
    DrawRewardView(s, *c);
  else
    DrawRewardEditor(s, *c);
}

//-----------------------------------------------------------------------------
// [SECTION] Training
//-----------------------------------------------------------------------------

void DrawTrainingPanel(WorkbenchState& s) {
  if (NoRun(s)) return;
  const CandidateView* c = NoCandidate(s);
  if (c == nullptr) return;
  const TrainingCurves& t = c->curves;
  // a warm-started candidate's budget is the refinement one, not --steps
  const long long budget = c->budget > 0 ? c->budget : s.run.config.steps;
  ImGui::Text("Iteration %d, candidate %d: %d records, last step %lld of %lld (x axes: env steps)", c->iteration,
              c->candidate, t.records, t.last_step, budget);
  if (c->progress_total > 0 && c->status == CandidateStatus::kTraining) {
    ImGui::SameLine();
    // a paused worker makes no steps: its last rate would read as frozen
    const std::string rate = s.run.paused ? "paused" : fmt::format("{:.0f} env steps/s", c->steps_per_s);
    ImGui::TextColored(s.run.paused ? kWarn : kBusy, "%s", rate.c_str());
    MarkText(s, "training.rate", rate);
  }
  if (t.bad_lines > 0) {
    ImGui::SameLine();
    ImGui::TextColored(kWarn, "(%d unreadable lines)", t.bad_lines);
  }
  for (const auto& [name, note] : {std::pair{"training.start", &c->training_start},
                                   std::pair{"training.end", &c->training_end}}) {
    if (note->empty()) continue;
    ImGui::PushStyleColor(ImGuiCol_Text, ImGui::GetStyleColorVec4(ImGuiCol_TextDisabled));
    ImGui::TextWrapped("%s", note->c_str());
    ImGui::PopStyleColor();
    MarkText(s, name, *note);
  }
  ImGui::Separator();
  ImGui::BeginChild("plots", ImVec2(0, 0), false);
  const ImU32 palette[] = {IM_COL32(90, 170, 255, 255),  IM_COL32(255, 160, 60, 255),
                           IM_COL32(110, 210, 110, 255), IM_COL32(230, 90, 90, 255),
                           IM_COL32(190, 130, 255, 255), IM_COL32(240, 220, 80, 255)};
  float w = (ImGui::GetContentRegionAvail().x - ImGui::GetStyle().ItemSpacing.x) * 0.5f;
  float h = std::max(90.0f, ImGui::GetFontSize() * 7.5f);
  struct Plot {
    std::string title;
    std::vector<PlotLine> lines;
  };
  std::vector<Plot> plots;
  // every candidate of the run by iteration, and of this iteration over steps
  std::map<int, Series> scores;
  for (const IterationView& it : s.run.iterations)
    for (const CandidateView& other : it.candidates)
      if (other.score >= 0) scores[other.candidate].Add(it.index, other.score);
  Plot across{"task_score of every candidate, by iteration", {}};
  for (const auto& [cand, series] : scores)
    across.lines.push_back({&series, "candidate " + std::to_string(cand), PaletteColor(cand)});
  Plot overlay{"evaluation mean return, every candidate of iteration " + std::to_string(c->iteration), {}};
  Plot overlay_score{"evaluation task_score, every candidate of iteration " + std::to_string(c->iteration), {}};
  if (const IterationView* it = s.run.iteration(c->iteration))
    for (const CandidateView& other : it->candidates) {
      const std::string name = "candidate " + std::to_string(other.candidate);
      overlay.lines.push_back({&other.curves.eval_return, name, PaletteColor(other.candidate)});
      if (!other.curves.eval_task_score.empty())
        overlay_score.lines.push_back({&other.curves.eval_task_score, name, PaletteColor(other.candidate)});
    }
  plots.push_back({"episode return and evaluation mean return",
                   {{&t.episode_return, "episode return", palette[0]},
                    {&t.eval_return, "eval return", palette[1]}}});
  plots.push_back(std::move(overlay));
  if (!overlay_score.lines.empty()) plots.push_back(std::move(overlay_score));
  plots.push_back({"episode length", {{&t.episode_length, "length", palette[2]}}});
  int k = 0;
  for (const auto& [name, series] : t.terms)
    plots.push_back({"reward term: " + name + " (sum per episode)",
                     {{&series, name.c_str(), palette[k++ % 6]}}});
  const std::pair<const char*, const char*> scalars[] = {
      {"critic_loss", "critic loss"},
      {"actor_loss", "actor loss"},
      {"ent_coef", "alpha (entropy coefficient)"},
      {"entropy", "policy entropy"},
      {"env_steps_per_s", "env steps per second"}};
  for (const auto& [key, title] : scalars) {
    auto found = t.scalars.find(key);
    plots.push_back(
        {title, {{found == t.scalars.end() ? nullptr : &found->second, title, palette[k++ % 6]}}});
  }
  for (size_t i = 0; i < plots.size(); ++i) {
    if (i % 2 == 1) ImGui::SameLine();
    ImGui::BeginGroup();
    PlotCurves(plots[i].title.c_str(), plots[i].lines, ImVec2(w, h));
    ImGui::EndGroup();
  }
  PlotCurves(across.title.c_str(), across.lines, ImVec2(0, h), AxisUnit::kCount);
  ImGui::EndChild();
}

//-----------------------------------------------------------------------------
// [SECTION] Rollout
//-----------------------------------------------------------------------------

namespace {

std::string FileName(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

void DrawEpisodeChoice(const CandidateView& c, RolloutState& r) {
  if (c.episodes.empty()) {
    ImGui::TextDisabled("Iteration %d candidate %d has no recorded evaluation episode yet.",
                        c.iteration, c.candidate);
    return;
  }
  ImGui::SetNextItemWidth(ImGui::GetFontSize() * 12);
  std::string preview =
      FileName(c.episodes[std::clamp(r.episode_index, 0, (int)c.episodes.size() - 1)]);
  if (ImGui::BeginCombo("episode", preview.c_str())) {
    for (int i = 0; i < static_cast<int>(c.episodes.size()); ++i)
      if (ImGui::Selectable(FileName(c.episodes[i]).c_str(), i == r.episode_index))
        r.episode_index = i;
    ImGui::EndCombo();
  }
}

// play, speed, camera reset, the scrub bar and the state under the cursor
void DrawPlayback(RolloutState& r) {
  int states = static_cast<int>(r.episode.qpos.size());
  ImGui::SameLine();
  if (ImGui::Button(r.playing ? "Pause##play" : "Play##play")) r.playing = !r.playing;
  ImGui::SameLine();
  ImGui::SetNextItemWidth(ImGui::GetFontSize() * 5);
  const char* speeds[] = {"0.25x", "0.5x", "1x", "2x", "4x"};
  ImGui::Combo("speed", &r.speed_index, speeds, 5);
  ImGui::SameLine();
  if (ImGui::Button("Reset camera")) {
    r.azimuth = 90;
    r.elevation = -15;
    r.zoom = 1;
    r.camera_changed = true;
  }
  // advance: real time at the episode's control rate
  if (r.playing && r.episode.dt > 0) {
    r.cursor +=
        ImGui::GetIO().DeltaTime * kRolloutSpeeds[std::clamp(r.speed_index, 0, 4)] / r.episode.dt;
    if (r.cursor > states - 1) r.cursor = 0;
  }
  int step = std::clamp(static_cast<int>(r.cursor), 0, states - 1);
  ImGui::SetNextItemWidth(-1);
  if (ImGui::SliderInt("##scrub", &step, 0, states - 1, "state %d")) {
    r.cursor = step;
    r.playing = false;
  }
  // the header describes the frame on screen, which the renderer's thread
  // delivers a few states behind a playing cursor, so both read the same
  const int shown = ShownState(r, step);
  double ret = 0;
  for (int i = 0; i < shown && i < static_cast<int>(r.episode.reward.size()); ++i)
    ret += r.episode.reward[i];
  ImGui::Text("t = %.2f s   step %d / %d   reward %.3f   return %.2f   %s", shown * r.episode.dt,
              shown, r.episode.length(),
              shown > 0 && shown <= (int)r.episode.reward.size() ? r.episode.reward[shown - 1] : 0.0,
              ret, r.episode.terminated ? "(terminated)" : "");
}

// drag over the frame orbits the camera, the wheel zooms
void OrbitCamera(RolloutState& r) {
  ImGuiIO& io = ImGui::GetIO();
  if (ImGui::IsMouseDragging(ImGuiMouseButton_Left)) {
    r.azimuth -= io.MouseDelta.x * 0.4f;
    r.elevation = std::clamp(r.elevation - io.MouseDelta.y * 0.3f, -89.0f, 89.0f);
    r.camera_changed = true;
  }
  if (io.MouseWheel != 0) {
    r.zoom = std::clamp(r.zoom * (io.MouseWheel > 0 ? 0.9f : 1.1f), 0.2f, 5.0f);
    r.camera_changed = true;
  }
  ImGui::SetTooltip("drag: orbit   wheel: zoom");
}

// the rendered frame (4:3, in what the keyframes and export leave), or a placeholder
void DrawRolloutFrame(RolloutState& r, ImVec2 avail, float keyframe_h) {
  float export_h = ImGui::GetFrameHeightWithSpacing() * 2;
  float view_h = std::max(120.0f, avail.y - keyframe_h - export_h);
  float view_w = std::min(avail.x, view_h * 4.0f / 3.0f);
  view_h = view_w * 0.75f;
  r.view_width = std::max(64, static_cast<int>(view_w) / 2 * 2);
  r.view_height = std::max(48, static_cast<int>(view_h) / 2 * 2);
  ImVec2 p = ImGui::GetCursorScreenPos();
  if (r.frame.id != nullptr) {
    // GL rows are bottom first: flip v
    ImGui::Image(r.frame.id, ImVec2(view_w, view_h), ImVec2(0, 1), ImVec2(1, 0));
  } else {
    ImGui::InvisibleButton("no_frame", ImVec2(view_w, view_h));
    ImDrawList* draw = ImGui::GetWindowDrawList();
    draw->AddRectFilled(p, ImVec2(p.x + view_w, p.y + view_h), IM_COL32(30, 34, 40, 255));
    std::string text =
        r.loaded ? (r.renderer_status.empty() ? "rendering..." : r.renderer_status) : "no episode";
    draw->AddText(ImVec2(p.x + 10, p.y + 10), IM_COL32(200, 200, 200, 255), text.c_str());
  }
  if (ImGui::IsItemHovered()) OrbitCamera(r);
  if (!r.renderer_status.empty() && r.frame.id != nullptr)
    ImGui::TextDisabled("%s", r.renderer_status.c_str());
}

void DrawKeyframes(const RolloutState& r, ImVec2 avail, float keyframe_h) {
  ImGui::TextDisabled("keyframes");
  if (r.keyframes.id != nullptr && r.keyframes.height > 0) {
    float kh = keyframe_h - ImGui::GetTextLineHeightWithSpacing() * 1.5f;
    float kw = kh * r.keyframes.width / r.keyframes.height;
    if (kw > avail.x) {
      kh *= avail.x / kw;
      kw = avail.x;
    }
    ImGui::Image(r.keyframes.id, ImVec2(kw, kh));
  } else {
    ImGui::TextDisabled("%dx%d strip (%s)", r.keyframes_image.width, r.keyframes_image.height,
                        r.keyframes_path.c_str());
  }
}

void DrawVideoExport(WorkbenchState& s, const CandidateView& c) {
  RolloutState& r = s.rollout;
  ImGui::SetNextItemWidth(
      std::max(100.0f, ImGui::GetContentRegionAvail().x - ImGui::GetFontSize() * 12));
  ImGui::InputText("##export_path", &r.export_path);
  ImGui::SameLine();
  ImGui::BeginDisabled(c.episodes.empty() || r.export_state == JobState::kRunning ||
                       r.export_path.empty());
  if (ImGui::Button("Export video (Ctrl+E)")) {
    UiAction a{ActionType::kExportVideo};
    a.iteration = c.iteration;
    a.candidate = c.candidate;
    a.path = r.export_path;
    s.Push(a);
  }
  MarkButton(s, "rollout.export");
  ImGui::EndDisabled();
  if (!r.export_message.empty())
    ImGui::TextColored(JobColor(r.export_state), "%s", r.export_message.substr(0, 300).c_str());
}

}  // namespace

void DrawRolloutPanel(WorkbenchState& s) {
  if (NoRun(s)) return;
  const CandidateView* c = NoCandidate(s);
  if (c == nullptr) return;
  RolloutState& r = s.rollout;
  DrawEpisodeChoice(*c, r);
  if (!r.error.empty()) ImGui::TextColored(kBad, "%s", r.error.c_str());
  if (r.loaded) DrawPlayback(r);
  float keyframe_h =
      r.keyframes.id != nullptr || !r.keyframes_image.empty() ? ImGui::GetFontSize() * 7 : 0;
  ImVec2 avail = ImGui::GetContentRegionAvail();
  DrawRolloutFrame(r, avail, keyframe_h);
  if (keyframe_h > 0) DrawKeyframes(r, avail, keyframe_h);
  DrawVideoExport(s, *c);
}

//-----------------------------------------------------------------------------
// [SECTION] Verdict
//-----------------------------------------------------------------------------

namespace {

void MetricsTable(const char* id, const std::map<std::string, MetricStats>& metrics) {
  if (metrics.empty()) {
    ImGui::TextDisabled("none");
    return;
  }
  if (!ImGui::BeginTable(
          id, 5,
          ImGuiTableFlags_Borders | ImGuiTableFlags_RowBg | ImGuiTableFlags_SizingStretchProp))
    return;
  ImGui::TableSetupColumn("metric");
  for (const char* h : {"mean", "std", "min", "max"}) ImGui::TableSetupColumn(h);
  ImGui::TableHeadersRow();
  for (const auto& [name, agg] : metrics) {
    ImGui::TableNextRow();
    ImGui::TableNextColumn();
    ImGui::TextUnformatted(name.c_str());
    for (double v : {agg.mean, agg.std, agg.min, agg.max}) {
      ImGui::TableNextColumn();
      ImGui::Text("%.4g", v);
    }
  }
  ImGui::EndTable();
}

void DrawVerdict(WorkbenchState& s, const VerdictRecord& v, int iteration) {
  bool sat = v.satisfied;
  MarkText(s, "verdict.satisfied", sat ? "satisfied" : "not satisfied");
  ImGui::Text("Iteration %d:", iteration);
  ImGui::SameLine();
  ImGui::TextColored(sat ? kGood : kWarn, "%s", sat ? "satisfied" : "not satisfied");
  if (v.overridden) {
    ImGui::SameLine();
    const std::string said = fmt::format("(overridden by the user; PE said {})",
                                         v.pe_satisfied.value_or(false) ? "satisfied" : "not satisfied");
    ImGui::TextColored(kWarn, "%s", said.c_str());
    MarkText(s, "verdict.overridden", said);
  }
  ImGui::SameLine();
  ImGui::TextDisabled("best candidate %d, task score %.4g", v.best_candidate, v.task_score);
  ImGui::Separator();
  ImGui::TextUnformatted("Analysis");
  WrappedText(v.analysis.empty() ? std::string("(none)") : v.analysis);
  ImGui::Spacing();
  ImGui::TextUnformatted("Suggestions");
  if (!v.suggestions.empty()) {
    for (const auto& sug : v.suggestions) {
      ImGui::Bullet();
      WrappedText(sug);
    }
  } else {
    ImGui::TextDisabled("none");
  }
}

// What the product measured from the same episodes: posture, falls,
// motion, feet. Upside down or fallen shows in the warning colour.
void DrawPhysicsFacts(WorkbenchState& s, const PhysicsFacts& f) {
  ImGui::TextUnformatted(
      "Physics facts (measured by ARO from the episodes, not by generated code)");
  ImGui::SameLine();
  HelpMarker(
      "The simulator's own account of the recorded episodes: no reward or evaluation code "
      "wrote it. The judge is given it in its own section and checks the verdict against it.");
  const bool bad = f.too_much_upside_down() || f.too_often_fallen();
  std::string text = f.Describe();
  if (!text.empty() && text.back() == '\n') text.pop_back();
  if (bad) ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1.0f, 0.55f, 0.3f, 1.0f));
  ImGui::Indent();
  WrappedText(text);
  ImGui::Unindent();
  if (bad) ImGui::PopStyleColor();
  MarkText(s, "verdict.physics_facts", text);
}

void DrawCandidateMetrics(WorkbenchState& s, const CandidateView& c) {
  ImGui::Text("Metrics of candidate %d over evaluation episodes", c.candidate);
  MetricsTable("metrics", c.metrics ? c.metrics->metrics : std::map<std::string, MetricStats>());
  if (c.metrics && c.metrics->physics_facts) DrawPhysicsFacts(s, *c.metrics->physics_facts);
  if (!c.metrics || c.metrics->reward_terms.checkpoints.empty()) return;
  const bool open = ImGui::TreeNode("reward terms during training");
  MarkButton(s, "verdict.reward_terms");
  if (!open) return;
  // a term per row, a periodic evaluation per column; scrolls sideways
  // instead of running off the edge
  const std::vector<std::vector<std::string>> rows = RewardTermRows(c.metrics->reward_terms);
  const int columns = static_cast<int>(rows.front().size());
  if (columns <= 64 && ImGui::BeginTable("reward_terms", columns,
                                         ImGuiTableFlags_Borders | ImGuiTableFlags_ScrollX |
                                             ImGuiTableFlags_SizingFixedFit,
                                         ImVec2(0, ImGui::GetTextLineHeightWithSpacing() * (rows.size() + 1.5f)))) {
    ImGui::TableSetupScrollFreeze(1, 0);
    for (const std::string& head : rows.front()) ImGui::TableSetupColumn(head.c_str());
    ImGui::TableHeadersRow();
    for (size_t r = 1; r < rows.size(); ++r) {
      ImGui::TableNextRow();
      std::string shown;
      for (const std::string& cell : rows[r]) {
        ImGui::TableNextColumn();
        ImGui::TextUnformatted(cell.c_str());
        shown += (shown.empty() ? "" : " | ") + cell;
      }
      MarkText(s, "verdict.reward_terms", shown);
    }
    ImGui::EndTable();
  }
  ImGui::TreePop();
}

// A person's suggestions waiting for the next iteration, with a way to drop them.
void DrawPendingSuggestions(WorkbenchState& s) {
  const PendingSuggestions& pending = s.run.pending_suggestions;
  if (pending.lines.empty()) {
    ImGui::TextDisabled("No suggestions of yours pending.");
    return;
  }
  ImGui::Text("Pending for the next iteration (%s):",
              pending.replace ? "in place of the judge's" : "after the judge's");
  for (const std::string& line : pending.lines) {
    ImGui::BulletText("%s", line.c_str());
    MarkText(s, "verdict.pending", line);
  }
  if (ImGui::Button("Clear pending")) s.Push(UiAction{ActionType::kEditSuggestions});
  MarkButton(s, "verdict.clear_suggestions");
}

// overrides and edits for the next iteration (live runs only)
void DrawSteering(WorkbenchState& s, const IterationView& it) {
  ImGui::TextUnformatted("Steer the next iteration");
  if (!s.steerable()) {
    ImGui::SameLine();
    ImGui::TextDisabled("(needs a loop: this window's, or the process that drives the run)");
  } else if (s.following()) {
    ImGui::SameLine();
    ImGui::TextDisabled("(sent to pid %d through the command file)", s.driver->pid);
  }
  VerdictEdits& e = s.edits;
  if (e.loaded_for != it.index) {
    e.loaded_for = it.index;
    e.task = s.run.task;
    e.suggestions.clear();
    if (it.verdict)
      for (const auto& sug : it.verdict->suggestions) e.suggestions += sug + "\n";
  }
  ImGui::BeginDisabled(!s.steerable());
  if (ImGui::Button("Accept next verdict")) {
    UiAction a{ActionType::kOverrideVerdict};
    a.flag = true;
    s.Push(a);
  }
  ImGui::SameLine();
  if (ImGui::Button("Reject next verdict")) {
    UiAction a{ActionType::kOverrideVerdict};
    a.flag = false;
    s.Push(a);
  }
  MarkButton(s, "verdict.reject");
  ImGui::SameLine();
  HelpMarker(
      "Overrides the PE's verdict of the iteration in progress: accept ends the run as satisfied, "
      "reject makes the loop go on to the next iteration.");
  ImGui::SetNextItemWidth(-ImGui::GetFontSize() * 8);
  ImGui::InputText("##task_edit", &e.task);
  ImGui::SameLine();
  if (ImGui::Button("Set task")) {
    UiAction a{ActionType::kEditTask};
    a.text = e.task;
    s.Push(a);
  }
  ImGui::InputTextMultiline("##suggestions_edit", &e.suggestions,
                            ImVec2(-ImGui::GetFontSize() * 8, ImGui::GetTextLineHeight() * 5));
  MarkButton(s, "verdict.suggestions");
  ImGui::SameLine();
  if (ImGui::Button("Add suggestions")) {
    UiAction a{ActionType::kEditSuggestions};
    a.text = e.suggestions;
    a.flag = e.suggestions_replace;
    s.Push(a);
  }
  MarkButton(s, "verdict.set_suggestions");
  ImGui::Checkbox("use them instead of the judge's suggestions (else: after them)", &e.suggestions_replace);
  ImGui::SameLine();
  HelpMarker(
      "Suggestions (one per line) are added to those pending and go to the next iteration that "
      "starts (its EE, RFG and EFG), after the judge's suggestions or in their place. The Verdict "
      "panel of that iteration shows what it was given.");
  DrawPendingSuggestions(s);
  ImGui::EndDisabled();
}

}  // namespace

namespace {

// which suggestions the iteration's EE, RFG and EFG were given, and whose
void DrawSuggestionsUsed(const IterationView& it) {
  if (!it.suggestions || it.suggestions->used.empty()) return;
  const SuggestionsRecord& r = *it.suggestions;
  ImGui::Separator();
  if (r.user.empty())
    ImGui::Text("Iteration %d was given the judge's %zu suggestion(s):", it.index, r.judge.size());
  else if (r.user_replaces)
    ImGui::Text("Iteration %d was given your %zu suggestion(s) instead of the judge's %zu:", it.index,
                r.user.size(), r.judge.size());
  else
    ImGui::Text("Iteration %d was given the judge's %zu suggestion(s) and then your %zu:", it.index,
                r.judge.size(), r.user.size());
  const size_t first_user = r.user_replaces ? 0 : r.judge.size();
  for (size_t i = 0; i < r.used.size(); ++i)
    ImGui::BulletText("%s%s", i >= first_user && !r.user.empty() ? "(yours) " : "", r.used[i].c_str());
}

}  // namespace

void DrawVerdictPanel(WorkbenchState& s) {
  if (NoRun(s)) return;
  const IterationView* it = s.selected_iteration();
  if (it == nullptr) {
    ImGui::TextDisabled("Select an iteration.");
    return;
  }
  if (it->verdict) {
    DrawVerdict(s, *it->verdict, it->index);
  } else {
    ImGui::Text("Iteration %d: no verdict yet", it->index);
    if (!it->stage.empty()) {
      ImGui::SameLine();
      ImGui::TextColored(kBusy, "(%s)", it->stage.c_str());
    }
  }
  DrawSuggestionsUsed(*it);
  ImGui::Separator();
  if (const CandidateView* c = s.selected_candidate()) DrawCandidateMetrics(s, *c);
  ImGui::Separator();
  DrawSteering(s, *it);
}

//-----------------------------------------------------------------------------
// [SECTION] Log
//-----------------------------------------------------------------------------

void DrawLogPanel(WorkbenchState& s) {
  LogPanelState& log = s.log;
  if (ImGui::Button("Clear")) log.lines.clear();
  ImGui::SameLine();
  bool copy = ImGui::Button("Copy");
  ImGui::SameLine();
  ImGui::Checkbox("Auto-scroll", &log.auto_scroll);
  ImGui::SameLine();
  ImGui::Checkbox("Loop events", &log.show_events);
  ImGui::SameLine();
  log.filter.Draw("Filter (inc,-exc)", -ImGui::GetFontSize() * 9);
  MarkButton(s, "log.filter");
  ImGui::Separator();
  ImGui::BeginChild("log_lines", ImVec2(0, 0), false, ImGuiWindowFlags_HorizontalScrollbar);
  if (copy) ImGui::LogToClipboard();
  PushMono(s);
  auto color = [](int level) {
    if (level < 0) return kBusy;
    if (level >= spdlog::level::err) return kBad;
    if (level == spdlog::level::warn) return kWarn;
    if (level <= spdlog::level::debug) return kDim;
    return ImGui::GetStyleColorVec4(ImGuiCol_Text);
  };
  if (log.filter.IsActive() || !log.show_events) {
    for (const auto& line : log.lines) {
      if (line.level < 0 && !log.show_events) continue;
      if (!LogLinePasses(log.filter.InputBuf, line.text)) continue;
      ImGui::TextColored(color(line.level), "%s", line.text.c_str());
    }
  } else {
    ImGuiListClipper clipper;
    clipper.Begin(static_cast<int>(log.lines.size()));
    while (clipper.Step())
      for (int i = clipper.DisplayStart; i < clipper.DisplayEnd; ++i)
        ImGui::TextColored(color(log.lines[i].level), "%s", log.lines[i].text.c_str());
    clipper.End();
  }
  PopMono(s);
  if (copy) ImGui::LogFinish();
  if (log.auto_scroll && ImGui::GetScrollY() >= ImGui::GetScrollMaxY()) ImGui::SetScrollHereY(1.0f);
  ImGui::EndChild();
}

//-----------------------------------------------------------------------------
// [SECTION] windows and help
//-----------------------------------------------------------------------------

void ShowIterationsWindow(WorkbenchState& s, bool* p_open) {
  ImGui::SetNextWindowSize(ImVec2(360, 500), ImGuiCond_FirstUseEver);
  if (ImGui::Begin("Iterations##window", p_open)) DrawIterationsPanel(s);
  ImGui::End();
}

void ShowPanelWindow(Panel panel, WorkbenchState& s, bool* p_open) {
  ImGui::SetNextWindowSize(ImVec2(720, 520), ImGuiCond_FirstUseEver);
  std::string title = std::string(PanelTitle(panel)) + "##window";
  if (ImGui::Begin(title.c_str(), p_open)) {
    // a second copy of a panel must not share widget ids with the tab
    ImGui::PushID("window");
    DrawPanel(panel, s);
    ImGui::PopID();
  }
  ImGui::End();
}

void ShowHelpWindow(WorkbenchState& s, bool* p_open) {
  ImGui::SetNextWindowSize(ImVec2(560, 440), ImGuiCond_FirstUseEver);
  if (!ImGui::Begin("Help", p_open)) {
    ImGui::End();
    return;
  }
  MarkWindow(s, "help.window");
  ImGui::TextUnformatted("Shortcuts");
  if (ImGui::BeginTable("keys", 2, ImGuiTableFlags_RowBg | ImGuiTableFlags_SizingStretchProp)) {
    const char* keys[][2] = {{"Space", "pause / resume the loop (when no text field has focus)"},
                             {"Ctrl+R", "check the edited reward (screen, compile, smoke test)"},
                             {"Ctrl+E", "export the selected candidate's video"},
                             {"Ctrl+1 .. Ctrl+7", "switch panel"},
                             {"F1", "this help"},
                             {"Ctrl+Q", "quit (a running loop asks: stop and keep resumable, or stay)"},
                             {"Esc", "close a menu, this help or a dialog"},
                             {"drag / wheel", "orbit / zoom the rollout camera"}};
    for (auto& k : keys) {
      ImGui::TableNextRow();
      ImGui::TableNextColumn();
      ImGui::TextUnformatted(k[0]);
      ImGui::TableNextColumn();
      ImGui::TextUnformatted(k[1]);
    }
    ImGui::EndTable();
  }
  ImGui::Separator();
  WrappedText(
      "Iterations (left) selects the iteration and candidate every other panel shows. Prompts: "
      "each module's messages and reply, streaming while the LLM writes. Code: the reward "
      "(diff against the previous iteration, compile diagnostics under their lines; Edit, Check, "
      "Train as next candidate), the evaluation code and the environment description. Training: "
      "curves over env steps (hover for values). Rollout: the recorded evaluation episode rendered "
      "with MuJoCo, keyframes, video export. Verdict: metrics over episodes, the PE's analysis and "
      "suggestions, and overrides for the next iteration. Log: everything the core logs, "
      "filterable.");
  if (ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Escape))) *p_open = false;
  ImGui::End();
}

}  // namespace aro

namespace aro {

std::vector<unsigned> MissingGlyphs(const std::vector<std::string>& texts, const ImFont* mono) {
  std::vector<unsigned> missing;
  ImGuiContext* g = ImGui::GetCurrentContext();
  if (g == nullptr || g->IO.Fonts->Fonts.empty()) return missing;
  const ImFont* fonts[] = {g->IO.Fonts->Fonts[0], mono};
  for (const std::string& text : texts) {
    const char* p = text.c_str();
    const char* end = p + text.size();
    while (p < end) {
      unsigned c = 0;
      p += std::max(1, ImTextCharFromUtf8(&c, p, end));
      if (c < 0x20 || std::find(missing.begin(), missing.end(), c) != missing.end()) continue;
      for (const ImFont* f : fonts)
        if (f != nullptr && (c > 0xFFFF || f->FindGlyphNoFallback(static_cast<ImWchar>(c)) == nullptr)) {
          missing.push_back(c);
          break;
        }
    }
  }
  std::sort(missing.begin(), missing.end());
  return missing;
}

nlohmann::json WindowStateJson(const WorkbenchState& s) {
  nlohmann::json sent = nlohmann::json::array();  // commands to a followed run: "pause: taken"
  for (const SentCommand& c : s.sent) sent.push_back(c.Describe());
  // the Log panel's lines as its filter shows them (the last 200)
  nlohmann::json log_lines = nlohmann::json::array();
  for (const LogPanelState::Line& line : s.log.lines)
    if ((line.level >= 0 || s.log.show_events) && LogLinePasses(s.log.filter.InputBuf, line.text))
      log_lines.push_back(line.text);
  if (log_lines.size() > 200) log_lines.erase(log_lines.begin(), log_lines.end() - 200);
  // what the fonts cannot draw (ImGui would show '?') in the texts on screen
  nlohmann::json missing = nlohmann::json::array();
  std::vector<std::string> shown = {s.notice};
  for (const auto& [name, text] : s.texts) shown.push_back(text);
  for (const auto& line : log_lines) shown.push_back(line.get<std::string>());
  for (unsigned c : MissingGlyphs(shown, s.mono)) missing.push_back(fmt::format("U+{:04X}", c));
  nlohmann::json popups = nlohmann::json::array();
  if (ImGuiContext* g = ImGui::GetCurrentContext())
    for (const ImGuiPopupData& p : g->OpenPopupStack)
      if (p.Window != nullptr) popups.push_back(p.Window->Name);
  return {{"panel", PanelSlug(s.tab)},
          {"notice", s.notice},
          {"run", s.run.loaded ? s.run.dir : ""},
          {"status", s.run.status_name()},
          {"paused", s.run.paused},
          {"loop_running", s.loop_running},
          {"selected", {{"iteration", s.sel_iteration}, {"candidate", s.sel_candidate}}},
          {"popups", popups},
          {"cancel_confirm", s.cancel_confirm},
          {"close_requested", s.close_requested},
          {"stopping", s.stopping},
          {"help", s.show_help},
          {"driven_by", s.driver ? s.driver->Describe() : ""},
          {"export_path", s.rollout.export_path},
          {"log_filter", s.log.filter.InputBuf},
          {"log_lines", log_lines},
          {"export_message", s.rollout.export_message},
          {"sent", sent},
          {"texts", s.texts},
          {"glyphs_missing", missing},
          {"new_run",
           {{"task", s.new_run.config.task},
            {"steps", s.new_run.config.steps},
            {"iterations", s.new_run.config.iterations}}},
          {"window_bg_alpha",
           ImGui::GetCurrentContext() ? ImGui::GetStyle().Colors[ImGuiCol_WindowBg].w : 0.0f},
          {"popup_bg_alpha",
           ImGui::GetCurrentContext() ? ImGui::GetStyle().Colors[ImGuiCol_PopupBg].w : 0.0f},
          {"buttons", s.buttons}};
}

}  // namespace aro
