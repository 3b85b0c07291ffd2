// The HTML run report: what the page holds (from the GUI fixture run), and
// the page as Debian's headless Chromium renders it: the run's numbers in the
// DOM, no network request, a screenshot that is not blank.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>

#include "core/common/fs.h"
#include "core/report/html_report.h"
#include "core/video/image.h"
#include "tests/support/fixture_run.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

class HtmlReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = testing::MakeTempDir("aro_html");
    run_ = root_ + "/run";
    ASSERT_TRUE(testing::WriteFixtureRun(run_).ok());
  }
  void TearDown() override { fs::remove_all(root_); }
  std::string root_, run_;
};

TEST_F(HtmlReportTest, ThePageHoldsCodeDiffMetricsVerdictCurvesAndKeyframes) {
  HtmlReportOptions o;
  o.out_file = root_ + "/report.html";
  auto html = RunReportHtml(RunStore(run_), o);
  ASSERT_TRUE(html.ok()) << html.error();
  // reward code (escaped), and iteration 1's diff against iteration 0's best
  EXPECT_NE(html->find("#include &quot;aro_api.h&quot;"), std::string::npos);
  EXPECT_NE(html->find("reward code against the previous iteration's best"), std::string::npos);
  EXPECT_NE(html->find("<span class=\"add\">+ "), std::string::npos);
  EXPECT_NE(html->find("<span class=\"del\">- "), std::string::npos);
  EXPECT_NE(html->find("evaluation code"), std::string::npos);
  // metrics with mean, std, min and max
  EXPECT_NE(html->find("data-key=\"task_score\">0.42</td><td class=\"num\">0.05</td><td class=\"num\">0.37</td>"
                       "<td class=\"num\">0.47</td>"),
            std::string::npos);
  EXPECT_NE(html->find("<svg class=\"plot\""), std::string::npos);
  EXPECT_NE(html->find("reward term"), std::string::npos);
  EXPECT_NE(html->find("src=\"data:image/png;base64,"), std::string::npos);
  // self-contained: no script, no external URL of any kind
  EXPECT_EQ(html->find("<script"), std::string::npos);
  EXPECT_EQ(html->find("http:"), std::string::npos);
  EXPECT_EQ(html->find("https:"), std::string::npos);
}

TEST_F(HtmlReportTest, VideosAreLinkedRelativeToThePageOrEmbedded) {
  const std::string video = RunStore(run_).paths().video(0, 0);
  ASSERT_TRUE(WriteFileAtomic(video, "not really an mp4").ok());
  HtmlReportOptions o;
  o.out_file = root_ + "/pages/report.html";
  auto linked = RunReportHtml(RunStore(run_), o);
  ASSERT_TRUE(linked.ok());
  EXPECT_NE(linked->find("src=\"../run/iter_00/cand_00/video.mp4\""), std::string::npos);
  o.embed_video = true;
  auto embedded = RunReportHtml(RunStore(run_), o);
  ASSERT_TRUE(embedded.ok());
  EXPECT_NE(embedded->find("src=\"data:video/mp4;base64,"), std::string::npos);
  EXPECT_EQ(embedded->find("video.mp4\""), std::string::npos);
}

TEST_F(HtmlReportTest, ANonRunIsAnError) {
  EXPECT_FALSE(RunReportHtml(RunStore(root_), {}).ok());
}

// the first Chromium on PATH (Debian's headless shell is in the install list)
std::string Chromium() {
  for (const char* name : {"chromium-headless-shell", "chromium"})
    for (const char* dir : {"/usr/bin", "/usr/lib/chromium"})
      if (fs::exists(std::string(dir) + "/" + name)) return std::string(dir) + "/" + name;
  return "";
}

int RunShell(const std::string& command) {
  int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// every URL the browser's network stack touched, from its net log
std::vector<std::string> RequestedUrls(const std::string& net_log) {
  std::vector<std::string> urls;
  auto text = ReadFile(net_log);
  if (!text) return {"(no net log)"};
  static const std::regex kUrl("\"url\":\"([^\"]*)\"");
  for (std::sregex_iterator it(text->begin(), text->end(), kUrl), end; it != end; ++it)
    urls.push_back((*it)[1]);
  return urls;
}

TEST_F(HtmlReportTest, ChromiumShowsTheNumbersWithoutAnyNetworkRequest) {
  const std::string chromium = Chromium();
  ASSERT_FALSE(chromium.empty()) << "chromium-headless-shell is in scripts/packages.txt: run scripts/setup";
  const std::string page = root_ + "/report.html";
  auto html = RunReportHtml(RunStore(run_), {page, false});
  ASSERT_TRUE(html.ok());
  ASSERT_TRUE(WriteFileAtomic(page, *html).ok());
  const std::string flags = " --no-sandbox --disable-gpu --hide-scrollbars --no-first-run"
                            " --user-data-dir=" + root_ + "/profile";
  const std::string dom = root_ + "/dom.html", shot = root_ + "/shot.png", net = root_ + "/net.json";
  ASSERT_EQ(RunShell("timeout 90 " + chromium + flags + " --log-net-log=" + net + " --dump-dom file://" + page +
                " > " + dom + " 2>/dev/null"), 0);
  auto rendered = ReadFile(dom);
  ASSERT_TRUE(rendered.ok());
  // the numbers of the run, as the browser parsed them
  EXPECT_NE(rendered->find("data-key=\"task_score\">0.42</td>"), std::string::npos);
  EXPECT_NE(rendered->find("data-key=\"forward_velocity\">0.8</td>"), std::string::npos);
  EXPECT_NE(rendered->find("id=\"outcome\""), std::string::npos);
  EXPECT_NE(rendered->find("<svg class=\"plot\""), std::string::npos);
  EXPECT_EQ(RequestedUrls(net), std::vector<std::string>{});

  ASSERT_EQ(RunShell("timeout 90 " + chromium + flags + " --window-size=1200,1600 --screenshot=" + shot + " file://" +
                page + " > /dev/null 2>&1"), 0);
  auto png = ReadPng(shot);
  ASSERT_TRUE(png.ok()) << png.error();
  double sum = 0, sum2 = 0;
  const size_t n = png->rgb.size();
  for (uint8_t v : png->rgb) sum += v, sum2 += double(v) * v;
  const double variance = sum2 / n - (sum / n) * (sum / n);
  EXPECT_GT(variance, 100) << "the screenshot is (nearly) one colour";
  if (const char* keep = std::getenv("ARO_TEST_DUMP")) fs::copy_file(shot, std::string(keep) + "/report.png",
                                                                     fs::copy_options::overwrite_existing);
}

// The check above can fail: a page that loads an external image is caught.
TEST_F(HtmlReportTest, TheNetLogCatchesAnExternalRequest) {
  const std::string chromium = Chromium();
  ASSERT_FALSE(chromium.empty());
  const std::string page = root_ + "/external.html", net = root_ + "/net.json";
  ASSERT_TRUE(WriteFileAtomic(page, "<html><body><img src=\"http://127.0.0.1:9/x.png\"></body></html>").ok());
  ASSERT_EQ(RunShell("timeout 90 " + chromium + " --no-sandbox --disable-gpu --user-data-dir=" + root_ +
                "/profile --log-net-log=" + net + " --dump-dom file://" + page + " > /dev/null 2>&1"), 0);
  const auto urls = RequestedUrls(net);
  EXPECT_NE(std::find(urls.begin(), urls.end(), "http://127.0.0.1:9/x.png"), urls.end());
}


TEST(TaskTableHtmlTest, ARowPerTaskWithItsOutcomeAndTheBestCandidatesKeyframes) {
  const std::string root = testing::MakeTempDir("aro_table_html");
  ASSERT_TRUE(testing::WriteFixtureRun(root + "/01-hopper").ok());
  ASSERT_TRUE(RunStore(root + "/01-hopper").WriteBest(RunStore(root + "/01-hopper").Summarize()->iterations).ok());
  nlohmann::json rows = nlohmann::json::array();
  rows.push_back({{"robot", "hopper"}, {"task", "Move forward"}, {"run", root + "/01-hopper"}, {"success", true},
                  {"final", {{"task_score", 0.42}}}, {"iterations", 2}, {"wall_s", 12.0}});
  rows.push_back({{"robot", "humanoid"}, {"task", "Stand <still>"}, {"run", root + "/missing"},
                  {"error", "not run yet"}});
  const std::string html = TaskTableHtml(rows, "ARO task table");
  EXPECT_NE(html.find("1 of 2 tasks satisfied"), std::string::npos);
  EXPECT_NE(html.find("<td>Move forward</td><td>yes</td><td class=\"num\">0.420</td>"), std::string::npos);
  EXPECT_NE(html.find("Stand &lt;still&gt;"), std::string::npos);
  EXPECT_NE(html.find("not run yet"), std::string::npos);
  // one thumbnail: the run that has keyframes
  size_t thumbs = 0;
  for (size_t at = html.find("data:image/png;base64,"); at != std::string::npos;
       at = html.find("data:image/png;base64,", at + 1))
    ++thumbs;
  EXPECT_EQ(thumbs, 1u);
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace aro
