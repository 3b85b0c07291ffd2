// Offscreen OpenGL contexts for MuJoCo's renderer, with no display: EGL
// (the device platform, then Mesa's surfaceless platform) or OSMesa.
//
// Both libraries are opened with dlopen at run time, so the binary starts on
// machines where one of them is missing. MuJoCo 2.2 resolves its GL entry
// points once per process, with the GetProcAddress of whichever platform
// library it finds first; the context promotes its own library to global
// scope before mjr_makeContext so that MuJoCo picks the right one (see
// docs/rendering.md, "GL loading").
//
// Threads: a context is current on one thread at a time; create, use and
// destroy it on the thread that renders.
#ifndef ARO_CORE_RENDER_GL_CONTEXT_H_
#define ARO_CORE_RENDER_GL_CONTEXT_H_

#include <memory>
#include <string>

#include "core/common/result.h"

namespace aro {

enum class GlBackend { kAuto, kEgl, kOsmesa };

// "auto", "egl", "osmesa"
const char* GlBackendName(GlBackend backend);
Result<GlBackend> ParseGlBackend(const std::string& name);

class GlContext {
 public:
  // Creates a compatibility-profile context and makes it current. kAuto tries
  // EGL (device platform, then surfaceless), then OSMesa. width/height size
  // the OSMesa default framebuffer (MuJoCo renders into its own FBO anyway).
  static Result<std::unique_ptr<GlContext>> Create(GlBackend requested, int width = 640,
                                                   int height = 480);
  virtual ~GlContext() = default;

  virtual Status MakeCurrent() = 0;
  GlBackend backend() const { return backend_; }
  // e.g. "egl/surfaceless" or "egl/device#0" or "osmesa"
  const std::string& platform() const { return platform_; }
  // GL_VERSION and GL_RENDERER of the current context
  const std::string& gl_version() const { return gl_version_; }
  const std::string& gl_renderer() const { return gl_renderer_; }
  // one line for logs: platform, version, renderer
  std::string Describe() const;

  // Before mjr_makeContext: makes this backend's GetProcAddress the one
  // MuJoCo's loader finds. Returns an error when MuJoCo already bound its GL
  // functions to another backend in this process in a way that cannot work
  // (an EGL-loaded process cannot drive an OSMesa context and vice versa on
  // non-Mesa EGL).
  Status PrepareMujocoLoader();

 protected:
  GlContext() = default;
  GlBackend backend_ = GlBackend::kAuto;
  std::string platform_;
  std::string gl_version_;
  std::string gl_renderer_;
  std::string library_;  // soname of the platform library
  bool mesa_ = false;    // GL_VERSION names Mesa (shares libglapi)
};

// The backend MuJoCo's GL loader is bound to in this process (kAuto: none
// yet). Bound to OSMesa, Mesa EGL contexts still work; bound to EGL, OSMesa
// contexts cannot (glvnd's stubs dispatch only to EGL/GLX contexts).
GlBackend MujocoGlBinding();

}  // namespace aro

#endif  // ARO_CORE_RENDER_GL_CONTEXT_H_
