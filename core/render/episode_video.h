// Recorded episode -> MP4 video and PNG keyframe strip. Each state is set
// (qpos, qvel, time) and mj_forward recomputes positions, so the video shows
// exactly what the evaluation measured.
//
// Threads: any thread; each call makes and frees its own GL context.
#ifndef ARO_CORE_RENDER_EPISODE_VIDEO_H_
#define ARO_CORE_RENDER_EPISODE_VIDEO_H_

#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/render/renderer.h"
#include "core/sim/episode.h"

namespace aro {

struct RenderOutputs {
  std::string mp4_path;        // empty when not written
  std::string keyframes_path;  // empty when not written
  int frames = 0;              // video frames
  double fps = 0;
  double duration_s = 0;
  std::string codec;           // "libx264" or "mpeg4"
  std::string gl;              // GlContext::Describe()
  double render_s = 0;         // wall time rendering (incl. mj_forward)
  double encode_s = 0;         // wall time encoding
  std::vector<int> keyframe_states;  // episode state index of each keyframe
};

// Output frame rate: options.fps if set, else the control rate 1/dt, divided
// by the smallest whole number that brings it to options.max_fps or below.
double VideoFps(double dt, const RenderOptions& options);

// Episode state shown in video frame `frame` at `fps` (nearest state).
int StateForFrame(int frame, double fps, double dt, int states);

// The MJCF file of the robot an episode names (RecordedEpisode.robot: a
// registry name or an MJCF path; a relative path is also tried next to the
// episode file).
Result<std::string> EpisodeMjcfPath(const RecordedEpisode& episode, const std::string& episode_path);

// Renders `episode` with the robot in `mjcf_path`. Either output path may be
// empty to skip it. The model must match the episode (nq, nv).
Result<RenderOutputs> RenderEpisodeVideo(const RecordedEpisode& episode,
                                         const std::string& mjcf_path,
                                         const RenderOptions& options,
                                         const std::string& mp4_path,
                                         const std::string& keyframes_png_path);

// Same, with a model already loaded (not modified, not freed).
Result<RenderOutputs> RenderEpisodeVideo(const RecordedEpisode& episode, const mjModel* model,
                                         const RenderOptions& options,
                                         const std::string& mp4_path,
                                         const std::string& keyframes_png_path);

}  // namespace aro

#endif  // ARO_CORE_RENDER_EPISODE_VIDEO_H_
