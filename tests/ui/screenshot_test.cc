// Under Xvfb, the real app (`aro gui RUN --screenshot-dir DIR`) opens the
// fixture run and writes one screenshot per panel; each must not be blank
// and each must differ from the others. They stay in build/screenshots/ for
// a person to look at.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/common/fs.h"
#include "core/video/image.h"
#include "tests/support/test_support.h"
#include "tests/support/fixture_run.h"
#include "ui/workbench.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

double LumaStddev(const Image& img) {
  double sum = 0, sum2 = 0;
  size_t n = static_cast<size_t>(img.width) * img.height;
  for (size_t i = 0; i < n; ++i) {
    double y = 0.299 * img.rgb[3 * i] + 0.587 * img.rgb[3 * i + 1] + 0.114 * img.rgb[3 * i + 2];
    sum += y;
    sum2 += y * y;
  }
  double mean = sum / n;
  return std::sqrt(std::max(0.0, sum2 / n - mean * mean));
}

// share of pixels that differ between two same-size images
double DifferentPixels(const Image& a, const Image& b) {
  if (a.width != b.width || a.height != b.height) return 1;
  size_t n = static_cast<size_t>(a.width) * a.height, diff = 0;
  for (size_t i = 0; i < n; ++i)
    if (std::abs(a.rgb[3 * i] - b.rgb[3 * i]) + std::abs(a.rgb[3 * i + 1] - b.rgb[3 * i + 1]) +
            std::abs(a.rgb[3 * i + 2] - b.rgb[3 * i + 2]) >
        24)
      ++diff;
  return static_cast<double>(diff) / n;
}

TEST(GuiScreenshots, EveryPanelUnderXvfbIsNotBlank) {
  if (!fs::exists("/usr/bin/xvfb-run"))
    GTEST_SKIP() << "xvfb-run is missing (package xvfb in scripts/packages.txt)";
  std::string aro = testing::AroExecutable();
  if (!fs::exists(aro)) GTEST_SKIP() << "the aro executable is not built: " << aro;
  std::string tmp = testing::MakeTempDir("aro_ui_shots");
  std::string run = tmp + "/run";
  Status s = testing::WriteFixtureRun(run);
  ASSERT_TRUE(s.ok()) << s.error();
  std::string out = ARO_SCREENSHOT_DIR;
  std::error_code ec;
  fs::create_directories(out, ec);
  std::vector<std::string> names;
  for (int i = 0; i < kPanelCount; ++i) names.push_back(PanelSlug(static_cast<Panel>(i)));
  names.push_back("help");
  for (const auto& n : names) fs::remove(out + "/" + n + ".png", ec);

  std::string log = tmp + "/gui.log";
  // the user's config folder stays untouched
  std::string cmd = "XDG_CONFIG_HOME='" + tmp +
                    "/config' xvfb-run -a -s '-screen 0 1280x800x24' '" + aro + "' gui '" + run +
                    "' --screenshot-dir '" + out + "' --frames 8 > '" + log + "' 2>&1";
  int rc = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  ASSERT_EQ(rc, 0) << cmd << "\n" << text.str();
  EXPECT_NE(text.str().find("rollout frame: rendered"), std::string::npos)
      << "the Rollout panel showed no MuJoCo frame:\n"
      << text.str();

  std::vector<Image> images;
  for (const auto& n : names) {
    auto img = ReadPng(out + "/" + n + ".png");
    ASSERT_TRUE(img.ok()) << n << ": " << img.error() << "\n" << text.str();
    EXPECT_EQ(img->width, 1280) << n;
    EXPECT_EQ(img->height, 800) << n;
    EXPECT_GT(LumaStddev(*img), 8.0) << n << " looks blank";
    images.push_back(std::move(img).value());
  }
  for (size_t i = 0; i < images.size(); ++i)
    for (size_t j = i + 1; j < images.size(); ++j)
      EXPECT_GT(DifferentPixels(images[i], images[j]), 0.01)
          << names[i] << " and " << names[j] << " look the same";
  fs::remove_all(tmp, ec);
}

}  // namespace
}  // namespace aro
