// A short hopper rollout becomes an MP4 (reopened with libavformat: frame
// count, duration, codec) and a PNG keyframe strip (read back with libpng).
#include "core/render/episode_video.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/video/image.h"
#include "core/video/video_writer.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

// `steps` control steps of hopper (frame skip 4: dt 0.008, 125 Hz) under a
// fixed open-loop action, recorded like an evaluation does
RecordedEpisode Rollout(const mjModel* m, int steps) {
  RecordedEpisode e;
  e.robot = "hopper";
  e.dt = 4 * m->opt.timestep;
  e.nq = m->nq;
  e.nv = m->nv;
  e.nu = m->nu;
  mjData* d = mj_makeData(m);
  for (int t = 0; t <= steps; ++t) {
    e.qpos.emplace_back(d->qpos, d->qpos + m->nq);
    e.qvel.emplace_back(d->qvel, d->qvel + m->nv);
    if (t == steps) break;
    std::vector<double> a(m->nu, 0.3 * ((t / 5) % 2 ? 1 : -1));
    std::copy(a.begin(), a.end(), d->ctrl);
    for (int k = 0; k < 4; ++k) mj_step(m, d);
    e.action.push_back(a);
    e.reward.push_back(1.0);
  }
  mj_deleteData(d);
  return e;
}

TEST(EpisodeVideoTest, FrameRateFromControlRate) {
  RenderOptions options;  // max_fps 60
  EXPECT_NEAR(VideoFps(0.008, options), 125.0 / 3, 1e-9);  // hopper: every third step
  EXPECT_NEAR(VideoFps(0.05, options), 20, 1e-9);           // slow control: every step
  EXPECT_NEAR(VideoFps(1.0 / 60, options), 60, 1e-9);
  options.fps = 30;
  EXPECT_EQ(VideoFps(0.008, options), 30);
  // 30 fps over 125 Hz states: nearest recorded state, clamped to the end
  EXPECT_EQ(StateForFrame(0, 30, 0.008, 100), 0);
  EXPECT_EQ(StateForFrame(1, 30, 0.008, 100), 4);  // 0.0333 s / 0.008 = 4.17
  EXPECT_EQ(StateForFrame(3, 125.0 / 3, 0.008, 100), 9);
  EXPECT_EQ(StateForFrame(1000, 30, 0.008, 100), 99);
}

TEST(EpisodeVideoTest, RolloutBecomesMp4AndKeyframeStrip) {
  std::string mjcf = AssetPath("robots/hopper.xml");
  char error[1000] = "";
  mjModel* m = mj_loadXML(mjcf.c_str(), nullptr, error, sizeof(error));
  ASSERT_NE(m, nullptr) << error;
  RecordedEpisode episode = Rollout(m, 60);  // 61 states, 0.48 s
  mj_deleteModel(m);

  // the video may go into folders that do not exist yet
  std::string dir = testing::MakeTempDir("aro_render");
  RenderOptions options;
  options.width = 160;
  options.height = 120;
  options.gl = GlBackend::kOsmesa;
  if (MujocoGlBinding() == GlBackend::kEgl) options.gl = GlBackend::kEgl;
  options.task = "hop";
  options.keyframes = 6;
  options.keyframe_width = 40;
  options.keyframe_height = 30;
  auto out = RenderEpisodeVideo(episode, mjcf, options, dir + "/not/yet/episode.mp4", dir + "/keys.png");
  ASSERT_TRUE(out.ok()) << out.error();

  // 125 Hz -> every third state: 0.48 s * 41.67 fps = 20 intervals, 21 frames
  EXPECT_NEAR(out->fps, 125.0 / 3, 1e-6);
  EXPECT_EQ(out->frames, 21);
  auto info = ProbeVideo(dir + "/not/yet/episode.mp4");
  ASSERT_TRUE(info.ok()) << info.error();
  EXPECT_EQ(info->frames, 21);
  EXPECT_EQ(info->codec, HaveX264() ? "h264" : "mpeg4");
  EXPECT_EQ(out->codec, HaveX264() ? "libx264" : "mpeg4");
  EXPECT_EQ(info->pix_fmt, "yuv420p");
  EXPECT_EQ(info->width, 160);
  EXPECT_EQ(info->height, 120);
  EXPECT_NEAR(info->duration_s, 21 / (125.0 / 3), 0.03);
  EXPECT_NEAR(info->fps, 125.0 / 3, 0.01);

  // the video's first frame shows the scene, not a blank buffer
  auto first = ReadVideoFrame(dir + "/not/yet/episode.mp4", 0);
  ASSERT_TRUE(first.ok()) << first.error();
  double sum = 0, sum2 = 0;
  for (uint8_t v : first->rgb) sum += v, sum2 += double(v) * v;
  double n = first->rgb.size();
  EXPECT_GT(sum2 / n - (sum / n) * (sum / n), 50);

  // strip: 6 frames of 40x30 side by side, first and last state included
  auto strip = ReadPng(dir + "/keys.png");
  ASSERT_TRUE(strip.ok()) << strip.error();
  EXPECT_EQ(strip->width, 6 * 40);
  EXPECT_EQ(strip->height, 30);
  ASSERT_EQ(out->keyframe_states.size(), 6u);
  EXPECT_EQ(out->keyframe_states.front(), 0);
  EXPECT_EQ(out->keyframe_states.back(), 60);
  // the robot moves: first and last keyframes differ
  auto tile = [&](int k) {
    std::vector<uint8_t> px;
    for (int y = 0; y < 30; ++y)
      px.insert(px.end(), strip->rgb.begin() + (y * 240 + k * 40) * 3,
                strip->rgb.begin() + (y * 240 + k * 40 + 40) * 3);
    return px;
  };
  EXPECT_NE(tile(0), tile(5));
  std::filesystem::remove_all(dir);
}

TEST(EpisodeVideoTest, MismatchedModelIsAnError) {
  std::string mjcf = AssetPath("robots/hopper.xml");
  RecordedEpisode episode;
  episode.dt = 0.01;
  episode.qpos = {{0, 0}};
  episode.qvel = {{0, 0}};
  auto out = RenderEpisodeVideo(episode, mjcf, RenderOptions{}, "/tmp/never.mp4", "");
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.error().find("nq"), std::string::npos) << out.error();
  EXPECT_FALSE(RenderEpisodeVideo(RecordedEpisode{}, mjcf, RenderOptions{}, "/tmp/n.mp4", "").ok());
}

// `aro render RUN` finds the best candidate's episode through best.json
TEST(EpisodeVideoTest, AroRenderResolvesRunFolder) {
  std::string exe = testing::AroExecutable();
  ASSERT_TRUE(std::filesystem::exists(exe)) << exe << " is not built";
  std::string mjcf = AssetPath("robots/hopper.xml");
  char error[1000] = "";
  mjModel* m = mj_loadXML(mjcf.c_str(), nullptr, error, sizeof(error));
  ASSERT_NE(m, nullptr) << error;
  std::string run = testing::MakeTempDir("aro_render_run");
  std::filesystem::create_directories(run + "/iter_00/cand_00/eval");
  std::filesystem::create_directories(run + "/iter_00/cand_01/eval");
  ASSERT_TRUE(SaveEpisode(run + "/iter_00/cand_00/eval/episode_000.json", Rollout(m, 30)).ok());
  ASSERT_TRUE(SaveEpisode(run + "/iter_00/cand_01/eval/episode_000.json", Rollout(m, 12)).ok());
  mj_deleteModel(m);
  // the best is cand_00 although cand_01 sorts last
  ASSERT_TRUE(WriteJsonAtomic(run + "/best.json", {{"iteration", 0}, {"candidate", 0},
                                                   {"dir", "iter_00/cand_00"}}).ok());
  std::string out = run + "/best.mp4";
  std::string command = "'" + exe + "' render '" + run + "' --out '" + out +
                        "' --width 96 --height 64 --gl osmesa 2>/dev/null";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  auto info = ProbeVideo(out);
  ASSERT_TRUE(info.ok()) << info.error();
  EXPECT_EQ(info->frames, 11);  // 30 steps at 125 Hz, every third: 0.24 s -> 11 frames
  EXPECT_EQ(info->width, 96);
  // a folder without episodes is a usage error (exit 2)
  std::string empty = run + "/iter_00/cand_01/train";
  std::filesystem::create_directories(empty);
  command = "'" + exe + "' render '" + empty + "' --out '" + run + "/x.mp4' >/dev/null 2>&1";
  int rc = std::system(command.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 2) << rc;
  std::filesystem::remove_all(run);
}

}  // namespace
}  // namespace aro
