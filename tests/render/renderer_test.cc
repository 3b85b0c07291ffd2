// Renders a robot with each GL backend; on this machine (no GPU) EGL runs on
// Mesa's llvmpipe through the device platform's software device or the
// surfaceless platform.
//
// MuJoCo binds its GL functions once per process; ctest runs each test in
// its own process. Run directly, the OSMesa tests come first, since Mesa EGL
// still works after an OSMesa binding (the reverse does not).
#include <dlfcn.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>

#include "core/common/paths.h"
#include "core/render/renderer.h"
#include "core/video/image.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

constexpr int kWidth = 160;
constexpr int kHeight = 120;

// hopper with its body geoms recoloured pure red (the floor and sky are
// blue-grey), so robot pixels can be told from the background
mjModel* RedHopper(bool hide_robot) {
  char error[1000] = "";
  mjModel* m = mj_loadXML(AssetPath("robots/hopper.xml").c_str(), nullptr, error, sizeof(error));
  if (m == nullptr) {
    ADD_FAILURE() << "hopper.xml: " << error;
    return nullptr;
  }
  for (int g = 0; g < m->ngeom; ++g) {
    if (m->geom_bodyid[g] == 0) continue;  // world geoms: the floor
    m->geom_matid[g] = -1;
    m->geom_rgba[4 * g + 0] = 1;
    m->geom_rgba[4 * g + 1] = 0;
    m->geom_rgba[4 * g + 2] = 0;
    m->geom_rgba[4 * g + 3] = hide_robot ? 0 : 1;
  }
  return m;
}

struct ImageStats {
  double variance = 0;
  double red_fraction = 0;
};

ImageStats Stats(const std::vector<uint8_t>& rgb) {
  ImageStats s;
  double sum = 0, sum2 = 0;
  size_t red = 0, pixels = rgb.size() / 3;
  for (size_t i = 0; i < pixels; ++i) {
    int r = rgb[3 * i], g = rgb[3 * i + 1], b = rgb[3 * i + 2];
    double lum = (r + g + b) / 3.0;
    sum += lum;
    sum2 += lum * lum;
    if (r > 60 && r > 2 * g && r > 2 * b) ++red;
  }
  s.variance = sum2 / pixels - (sum / pixels) * (sum / pixels);
  s.red_fraction = static_cast<double>(red) / pixels;
  return s;
}

// Whether the platform library of a backend is installed. The sonames are
// Debian's (libegl1, libosmesa6), named here rather than taken from
// gl_context.cc, so that a renderer that stops finding an installed library
// fails instead of skipping.
bool GlLibraryInstalled(GlBackend gl) {
  const char* soname = gl == GlBackend::kEgl ? "libEGL.so.1" : "libOSMesa.so.8";
  // left open: the renderer opens it anyway, and Mesa dislikes being unloaded
  return dlopen(soname, RTLD_NOW | RTLD_LOCAL) != nullptr;
}

// Renders the hopper's initial pose; skips only when the backend's library is
// not installed: with it installed, any failure to render is a failure.
void RenderHopper(GlBackend gl, RenderQuality quality) {
  if (gl == GlBackend::kOsmesa && MujocoGlBinding() == GlBackend::kEgl) {
    GTEST_SKIP() << "MuJoCo is bound to EGL in this process; ctest runs this test alone";
  }
  if (!GlLibraryInstalled(gl)) GTEST_SKIP() << GlBackendName(gl) << ": library not installed";
  std::vector<uint8_t> images[2];
  std::string platform;
  for (int hide = 0; hide < 2; ++hide) {
    mjModel* m = RedHopper(hide == 1);
    ASSERT_NE(m, nullptr);
    mjData* d = mj_makeData(m);
    mj_forward(m, d);
    RenderOptions options;
    options.width = kWidth;
    options.height = kHeight;
    options.gl = gl;
    options.quality = quality;
    options.overlay = false;
    auto renderer = Renderer::Create(m, options);
    if (!renderer.ok()) {
      mj_deleteData(d);
      mj_deleteModel(m);
      FAIL() << renderer.error();
    }
    platform = (*renderer)->context().platform();
    EXPECT_NE((*renderer)->context().gl_version().find("Compatibility"), std::string::npos)
        << (*renderer)->context().gl_version();
    ASSERT_TRUE((*renderer)->Render(d, nullptr, &images[hide]).ok());
    ASSERT_EQ(images[hide].size(), static_cast<size_t>(kWidth * kHeight * 3));
    renderer->reset();
    mj_deleteData(d);
    mj_deleteModel(m);
  }
  if (const char* dump = std::getenv("ARO_TEST_DUMP")) {
    (void)WritePng(std::string(dump) + "/with.png", MakeImage(images[0].data(), kWidth, kHeight, true));
    (void)WritePng(std::string(dump) + "/without.png", MakeImage(images[1].data(), kWidth, kHeight, true));
  }
  ImageStats with = Stats(images[0]), without = Stats(images[1]);
  // not blank: sky gradient, checker floor, robot
  EXPECT_GT(with.variance, 50) << platform;
  EXPECT_GT(without.variance, 20) << platform;
  // the robot covers a visible share of the frame, and those red pixels are
  // the robot's: with it hidden there are none
  EXPECT_GT(with.red_fraction, 0.01) << platform;
  EXPECT_LT(without.red_fraction, 0.001) << platform;
  // the tracking camera centres the root: the middle column holds red
  int red_in_middle = 0;
  for (int y = 0; y < kHeight; ++y) {
    const uint8_t* p = &images[0][(static_cast<size_t>(y) * kWidth + kWidth / 2) * 3];
    red_in_middle += p[0] > 60 && p[0] > 2 * p[1] && p[0] > 2 * p[2];
  }
  EXPECT_GT(red_in_middle, kHeight / 10) << platform;
}

class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    const char* old = std::getenv(name);
    had_ = old != nullptr;
    if (had_) old_ = old;
    setenv(name, value, 1);
  }
  ~ScopedEnv() {
    if (had_) setenv(name_, old_.c_str(), 1);
    else unsetenv(name_);
  }

 private:
  const char* name_;
  bool had_ = false;
  std::string old_;
};

TEST(RendererTest, OsmesaFast) { RenderHopper(GlBackend::kOsmesa, RenderQuality::kFast); }

TEST(RendererTest, OsmesaFull) { RenderHopper(GlBackend::kOsmesa, RenderQuality::kFull); }

TEST(RendererTest, EglSurfaceless) {
  ScopedEnv only("ARO_EGL_PLATFORM", "surfaceless");
  RenderHopper(GlBackend::kEgl, RenderQuality::kFast);
}

TEST(RendererTest, EglDevice) {
  ScopedEnv only("ARO_EGL_PLATFORM", "device");
  RenderHopper(GlBackend::kEgl, RenderQuality::kFast);
}

TEST(RendererTest, AutoPicksAWorkingBackend) {
  if (!GlLibraryInstalled(GlBackend::kEgl) && !GlLibraryInstalled(GlBackend::kOsmesa)) {
    GTEST_SKIP() << "neither libEGL nor libOSMesa is installed";
  }
  auto context = GlContext::Create(GlBackend::kAuto, 64, 64);
  ASSERT_TRUE(context.ok()) << context.error();
  EXPECT_NE((*context)->backend(), GlBackend::kAuto);
  EXPECT_FALSE((*context)->gl_version().empty());
  EXPECT_NE((*context)->Describe().find((*context)->platform()), std::string::npos);
}

TEST(RendererTest, OverlayChangesPixels) {
  if (MujocoGlBinding() == GlBackend::kEgl) GTEST_SKIP() << "MuJoCo is bound to EGL in this process";
  if (!GlLibraryInstalled(GlBackend::kOsmesa)) GTEST_SKIP() << "osmesa: library not installed";
  mjModel* m = RedHopper(false);
  ASSERT_NE(m, nullptr);
  mjData* d = mj_makeData(m);
  mj_forward(m, d);
  RenderOptions options;
  options.width = kWidth;
  options.height = kHeight;
  options.gl = GlBackend::kOsmesa;
  options.task = "hop forward";
  auto renderer = Renderer::Create(m, options);
  ASSERT_TRUE(renderer.ok()) << renderer.error();
  std::vector<uint8_t> plain, text;
  ASSERT_TRUE((*renderer)->Render(d, nullptr, &plain).ok());
  OverlayInfo overlay;
  overlay.step = 12;
  overlay.has_reward = true;
  overlay.reward = 1.5;
  ASSERT_TRUE((*renderer)->Render(d, &overlay, &text).ok());
  EXPECT_NE(plain, text);
  renderer->reset();
  mj_deleteData(d);
  mj_deleteModel(m);
}

TEST(RendererTest, ParsesNames) {
  EXPECT_EQ(*ParseGlBackend("egl"), GlBackend::kEgl);
  EXPECT_EQ(*ParseGlBackend("osmesa"), GlBackend::kOsmesa);
  EXPECT_EQ(*ParseGlBackend("auto"), GlBackend::kAuto);
  EXPECT_FALSE(ParseGlBackend("glx").ok());
  EXPECT_EQ(*ParseRenderQuality("full"), RenderQuality::kFull);
  EXPECT_FALSE(ParseRenderQuality("best").ok());
}


// The hopper rendered with its root slid `x` metres forward (rootx is qpos 0).
std::vector<uint8_t> HopperAt(double x) {
  mjModel* m = RedHopper(false);
  if (m == nullptr) return {};
  mjData* d = mj_makeData(m);
  d->qpos[0] = x;
  mj_forward(m, d);
  RenderOptions options;
  options.width = kWidth;
  options.height = kHeight;
  options.gl = GlBackend::kOsmesa;
  options.overlay = false;
  std::vector<uint8_t> rgb;
  auto renderer = Renderer::Create(m, options);
  if (renderer.ok()) EXPECT_TRUE((*renderer)->Render(d, nullptr, &rgb).ok());
  else ADD_FAILURE() << renderer.error();
  renderer->reset();
  mj_deleteData(d);
  mj_deleteModel(m);
  return rgb;
}

double MeanAbsDifference(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  if (a.size() != b.size() || a.empty()) return 1e9;
  double sum = 0;
  for (size_t i = 0; i < a.size(); ++i) sum += std::abs(int(a[i]) - int(b[i]));
  return sum / a.size();
}

// 1 km past the end of the model's 40 m floor the robot still stands on the
// same checker pattern, in the same place relative to it: the frame is the
// one it gets near the origin. Without the floor following, the lower half
// would be empty sky.
TEST(RendererTest, TheFloorStaysUnderAFarAwayRobot) {
  if (MujocoGlBinding() == GlBackend::kEgl) GTEST_SKIP() << "MuJoCo is bound to EGL in this process";
  if (!GlLibraryInstalled(GlBackend::kOsmesa)) GTEST_SKIP() << "osmesa: library not installed";
  std::vector<uint8_t> home = HopperAt(0.37), far = HopperAt(1000.37), off = HopperAt(0.87);
  if (const char* dump = std::getenv("ARO_TEST_DUMP")) {
    (void)WritePng(std::string(dump) + "/floor_home.png", MakeImage(home.data(), kWidth, kHeight, true));
    (void)WritePng(std::string(dump) + "/floor_far.png", MakeImage(far.data(), kWidth, kHeight, true));
  }
  EXPECT_LT(MeanAbsDifference(home, far), 1.0);
  // and the test can tell floors apart: half a checker period away, the
  // pattern under the robot differs
  EXPECT_GT(MeanAbsDifference(home, off), 2.0);
}

// The floor moves in the scene only: the model the renderer was given and a
// trajectory stepped between frames are bit for bit what they are without
// rendering.
TEST(RendererTest, TheMovingFloorLeavesPhysicsAlone) {
  if (MujocoGlBinding() == GlBackend::kEgl) GTEST_SKIP() << "MuJoCo is bound to EGL in this process";
  if (!GlLibraryInstalled(GlBackend::kOsmesa)) GTEST_SKIP() << "osmesa: library not installed";
  auto trajectory = [](mjModel* m, Renderer* renderer) {
    mjData* d = mj_makeData(m);
    std::vector<double> qpos;
    std::vector<uint8_t> rgb;
    for (int t = 0; t < 60; ++t) {
      for (int a = 0; a < m->nu; ++a) d->ctrl[a] = std::sin(0.3 * t + a);
      mj_step(m, d);
      if (renderer != nullptr) EXPECT_TRUE(renderer->Render(d, nullptr, &rgb).ok());
      qpos.insert(qpos.end(), d->qpos, d->qpos + m->nq);
    }
    mj_deleteData(d);
    return qpos;
  };
  auto model_bytes = [](const mjModel* m) {
    std::vector<uint8_t> buffer(mj_sizeModel(m));
    mj_saveModel(m, nullptr, buffer.data(), static_cast<int>(buffer.size()));
    return buffer;
  };
  mjModel* m = RedHopper(false);
  ASSERT_NE(m, nullptr);
  const std::vector<uint8_t> before = model_bytes(m);
  const std::vector<double> plain = trajectory(m, nullptr);
  RenderOptions options;
  options.width = kWidth;
  options.height = kHeight;
  options.gl = GlBackend::kOsmesa;
  auto renderer = Renderer::Create(m, options);
  ASSERT_TRUE(renderer.ok()) << renderer.error();
  EXPECT_EQ(trajectory(m, renderer->get()), plain);
  EXPECT_EQ(model_bytes(m), before);
  renderer->reset();
  mj_deleteModel(m);
}

}  // namespace
}  // namespace aro
