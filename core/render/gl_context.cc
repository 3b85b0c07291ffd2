#include "core/render/gl_context.h"

#include <dlfcn.h>

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/osmesa.h>

#include <cstdlib>
#include <cstring>
#include <mutex>
#include <vector>

#include "core/common/log.h"

namespace aro {
namespace {

using GetStringFn = const unsigned char* (*)(unsigned int);
using ProcFn = void* (*)(const char*);

// libraries stay loaded for the life of the process: Mesa does not like
// being unloaded, and MuJoCo keeps function pointers into them
void* OpenLibrary(const std::vector<const char*>& names, std::string* opened) {
  for (const char* name : names) {
    if (void* handle = dlopen(name, RTLD_NOW | RTLD_LOCAL)) {
      *opened = name;
      return handle;
    }
  }
  return nullptr;
}

bool HasExtension(const char* list, const char* name) {
  if (list == nullptr) return false;
  size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n) {
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  }
  return false;
}

std::string GlString(ProcFn get_proc, unsigned int name) {
  auto get_string = reinterpret_cast<GetStringFn>(get_proc("glGetString"));
  if (get_string == nullptr) return "";
  const unsigned char* s = get_string(name);
  return s ? reinterpret_cast<const char*>(s) : "";
}

// ---------------------------------------------------------------- EGL

struct EglApi {
  void* handle = nullptr;
  std::string soname;
  PFNEGLGETPROCADDRESSPROC GetProcAddress = nullptr;
  PFNEGLGETERRORPROC GetError = nullptr;
  PFNEGLGETDISPLAYPROC GetDisplay = nullptr;
  PFNEGLINITIALIZEPROC Initialize = nullptr;
  PFNEGLTERMINATEPROC Terminate = nullptr;
  PFNEGLQUERYSTRINGPROC QueryString = nullptr;
  PFNEGLCHOOSECONFIGPROC ChooseConfig = nullptr;
  PFNEGLBINDAPIPROC BindAPI = nullptr;
  PFNEGLCREATECONTEXTPROC CreateContext = nullptr;
  PFNEGLDESTROYCONTEXTPROC DestroyContext = nullptr;
  PFNEGLMAKECURRENTPROC MakeCurrent = nullptr;
  PFNEGLCREATEPBUFFERSURFACEPROC CreatePbufferSurface = nullptr;
  PFNEGLDESTROYSURFACEPROC DestroySurface = nullptr;
  PFNEGLRELEASETHREADPROC ReleaseThread = nullptr;
  // extensions
  PFNEGLQUERYDEVICESEXTPROC QueryDevicesEXT = nullptr;
  PFNEGLQUERYDEVICESTRINGEXTPROC QueryDeviceStringEXT = nullptr;
  PFNEGLGETPLATFORMDISPLAYEXTPROC GetPlatformDisplayEXT = nullptr;
};

Result<const EglApi*> LoadEgl() {
  static std::mutex mutex;
  static EglApi api;
  static bool tried = false;
  std::lock_guard<std::mutex> lock(mutex);
  if (!tried) {
    tried = true;
    api.handle = OpenLibrary({"libEGL.so.1", "libEGL.so"}, &api.soname);
    if (api.handle != nullptr) {
#define ARO_EGL_SYM(field, name) api.field = reinterpret_cast<decltype(api.field)>(dlsym(api.handle, name))
      ARO_EGL_SYM(GetProcAddress, "eglGetProcAddress");
      ARO_EGL_SYM(GetError, "eglGetError");
      ARO_EGL_SYM(GetDisplay, "eglGetDisplay");
      ARO_EGL_SYM(Initialize, "eglInitialize");
      ARO_EGL_SYM(Terminate, "eglTerminate");
      ARO_EGL_SYM(QueryString, "eglQueryString");
      ARO_EGL_SYM(ChooseConfig, "eglChooseConfig");
      ARO_EGL_SYM(BindAPI, "eglBindAPI");
      ARO_EGL_SYM(CreateContext, "eglCreateContext");
      ARO_EGL_SYM(DestroyContext, "eglDestroyContext");
      ARO_EGL_SYM(MakeCurrent, "eglMakeCurrent");
      ARO_EGL_SYM(CreatePbufferSurface, "eglCreatePbufferSurface");
      ARO_EGL_SYM(DestroySurface, "eglDestroySurface");
      ARO_EGL_SYM(ReleaseThread, "eglReleaseThread");
#undef ARO_EGL_SYM
      if (api.GetProcAddress != nullptr) {
        api.QueryDevicesEXT = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(
            api.GetProcAddress("eglQueryDevicesEXT"));
        api.QueryDeviceStringEXT = reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(
            api.GetProcAddress("eglQueryDeviceStringEXT"));
        api.GetPlatformDisplayEXT = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
            api.GetProcAddress("eglGetPlatformDisplayEXT"));
      }
    }
  }
  if (api.handle == nullptr) return MakeError("libEGL.so.1 not found (install libegl1)");
  if (api.GetProcAddress == nullptr || api.Initialize == nullptr ||
      api.CreateContext == nullptr || api.MakeCurrent == nullptr) {
    return MakeError("libEGL.so.1 lacks core EGL entry points");
  }
  return &api;
}

class EglContext : public GlContext {
 public:
  ~EglContext() override {
    if (context_ != EGL_NO_CONTEXT) {
      egl_->MakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      egl_->DestroyContext(display_, context_);
    }
    if (surface_ != EGL_NO_SURFACE) egl_->DestroySurface(display_, surface_);
    // the display is not terminated: EGL displays are per process and
    // reference counted only in some drivers; another context may use it
    if (egl_->ReleaseThread != nullptr) egl_->ReleaseThread();
  }

  Status MakeCurrent() override {
    if (egl_->MakeCurrent(display_, surface_, surface_, context_) != EGL_TRUE) {
      return MakeError("eglMakeCurrent failed: 0x" + Hex(egl_->GetError()));
    }
    return Status::Ok();
  }

  // Tries one display; on success *this is a current context.
  Status Init(const EglApi* egl, EGLDisplay display, const std::string& platform) {
    egl_ = egl;
    if (display == EGL_NO_DISPLAY) return MakeError(platform + ": no display");
    EGLint major = 0, minor = 0;
    if (egl->Initialize(display, &major, &minor) != EGL_TRUE) {
      return MakeError(platform + ": eglInitialize failed: 0x" + Hex(egl->GetError()));
    }
    display_ = display;
    if (egl->BindAPI(EGL_OPENGL_API) != EGL_TRUE) {
      return MakeError(platform + ": desktop OpenGL API not supported");
    }
    const char* extensions = egl->QueryString(display, EGL_EXTENSIONS);
    bool surfaceless = HasExtension(extensions, "EGL_KHR_surfaceless_context");

    EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT,
                               EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                               EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8,
                               EGL_ALPHA_SIZE, 8, EGL_DEPTH_SIZE, 24, EGL_STENCIL_SIZE, 8,
                               EGL_NONE};
    EGLConfig config = nullptr;
    EGLint count = 0;
    if (egl->ChooseConfig(display, config_attribs, &config, 1, &count) != EGL_TRUE ||
        count < 1) {
      // surfaceless displays may offer no pbuffer configs; MuJoCo needs none
      config_attribs[1] = 0;
      if (egl->ChooseConfig(display, config_attribs, &config, 1, &count) != EGL_TRUE ||
          count < 1) {
        return MakeError(platform + ": no OpenGL config with depth and stencil");
      }
      surfaceless = true;
    }
    // compatibility profile: MuJoCo 2.2 uses fixed-function GL
    EGLint context_attribs[] = {EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                EGL_CONTEXT_OPENGL_COMPATIBILITY_PROFILE_BIT, EGL_NONE};
    context_ = egl->CreateContext(display, config, EGL_NO_CONTEXT, context_attribs);
    if (context_ == EGL_NO_CONTEXT) {
      context_ = egl->CreateContext(display, config, EGL_NO_CONTEXT, nullptr);
    }
    if (context_ == EGL_NO_CONTEXT) {
      return MakeError(platform + ": eglCreateContext failed: 0x" + Hex(egl->GetError()));
    }
    if (!surfaceless) {
      EGLint pbuffer_attribs[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
      surface_ = egl->CreatePbufferSurface(display, config, pbuffer_attribs);
      if (surface_ == EGL_NO_SURFACE) {
        return MakeError(platform + ": no pbuffer and no surfaceless contexts");
      }
    }
    if (Status s = MakeCurrent(); !s.ok()) return MakeError(platform + ": " + s.error());
    backend_ = GlBackend::kEgl;
    platform_ = platform;
    library_ = egl->soname;
    ProcFn get_proc = reinterpret_cast<ProcFn>(egl->GetProcAddress);
    gl_version_ = GlString(get_proc, 0x1F02 /*GL_VERSION*/);
    gl_renderer_ = GlString(get_proc, 0x1F01 /*GL_RENDERER*/);
    if (gl_version_.empty()) return MakeError(platform + ": glGetString failed");
    if (gl_version_.find("Core Profile") != std::string::npos) {
      return MakeError(platform + ": only a core profile context (" + gl_version_ + ")");
    }
    mesa_ = gl_version_.find("Mesa") != std::string::npos;
    return Status::Ok();
  }

 private:
  static std::string Hex(EGLint v) {
    char buf[16];
    std::snprintf(buf, sizeof(buf), "%04x", static_cast<unsigned>(v));
    return buf;
  }
  const EglApi* egl_ = nullptr;
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  EGLSurface surface_ = EGL_NO_SURFACE;
};

// ARO_EGL_PLATFORM=device|surfaceless restricts the EGL platforms tried
// (tests and the benchmark use it to measure each one)
Result<std::unique_ptr<GlContext>> CreateEgl() {
  auto egl = LoadEgl();
  if (!egl.ok()) return MakeError(egl.error());
  const EglApi* api = *egl;
  const char* only = std::getenv("ARO_EGL_PLATFORM");
  std::string want = only ? only : "";
  const char* client = api->QueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  std::vector<std::string> failures;

  // device platform: works without a window system on NVIDIA and on Mesa
  if (want.empty() || want == "device") {
    if (api->QueryDevicesEXT != nullptr && api->GetPlatformDisplayEXT != nullptr &&
        HasExtension(client, "EGL_EXT_platform_device")) {
      EGLDeviceEXT devices[16];
      EGLint n = 0;
      if (api->QueryDevicesEXT(16, devices, &n) == EGL_TRUE && n > 0) {
        for (EGLint i = 0; i < n; ++i) {
          std::string name = "egl/device#" + std::to_string(i);
          if (api->QueryDeviceStringEXT != nullptr) {
            const char* ext = api->QueryDeviceStringEXT(devices[i], EGL_EXTENSIONS);
            if (HasExtension(ext, "EGL_MESA_device_software")) name += "(software)";
          }
          EGLDisplay display =
              api->GetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
          auto context = std::make_unique<EglContext>();
          Status s = context->Init(api, display, name);
          if (s.ok()) return std::unique_ptr<GlContext>(std::move(context));
          failures.push_back(s.error());
        }
      } else {
        failures.push_back("egl/device: no EGL devices");
      }
    } else {
      failures.push_back("egl/device: EGL_EXT_platform_device not supported");
    }
  }
  // Mesa's surfaceless platform: llvmpipe with no GPU and no display
  if (want.empty() || want == "surfaceless") {
    if (api->GetPlatformDisplayEXT != nullptr &&
        HasExtension(client, "EGL_MESA_platform_surfaceless")) {
      EGLDisplay display =
          api->GetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
      auto context = std::make_unique<EglContext>();
      Status s = context->Init(api, display, "egl/surfaceless");
      if (s.ok()) return std::unique_ptr<GlContext>(std::move(context));
      failures.push_back(s.error());
    } else {
      failures.push_back("egl/surfaceless: EGL_MESA_platform_surfaceless not supported");
    }
  }
  std::string message = "EGL: no usable platform";
  for (const auto& f : failures) message += "; " + f;
  return MakeError(message);
}

// ---------------------------------------------------------------- OSMesa

struct OsmesaApi {
  void* handle = nullptr;
  std::string soname;
  OSMesaContext (*CreateContextAttribs)(const int*, OSMesaContext) = nullptr;
  OSMesaContext (*CreateContextExt)(GLenum, GLint, GLint, GLint, OSMesaContext) = nullptr;
  void (*DestroyContext)(OSMesaContext) = nullptr;
  GLboolean (*MakeCurrent)(OSMesaContext, void*, GLenum, GLsizei, GLsizei) = nullptr;
  ProcFn GetProcAddress = nullptr;
};

Result<const OsmesaApi*> LoadOsmesa() {
  static std::mutex mutex;
  static OsmesaApi api;
  static bool tried = false;
  std::lock_guard<std::mutex> lock(mutex);
  if (!tried) {
    tried = true;
    api.handle = OpenLibrary({"libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"}, &api.soname);
    if (api.handle != nullptr) {
#define ARO_OSMESA_SYM(field, name) \
  api.field = reinterpret_cast<decltype(api.field)>(dlsym(api.handle, name))
      ARO_OSMESA_SYM(CreateContextAttribs, "OSMesaCreateContextAttribs");
      ARO_OSMESA_SYM(CreateContextExt, "OSMesaCreateContextExt");
      ARO_OSMESA_SYM(DestroyContext, "OSMesaDestroyContext");
      ARO_OSMESA_SYM(MakeCurrent, "OSMesaMakeCurrent");
      ARO_OSMESA_SYM(GetProcAddress, "OSMesaGetProcAddress");
#undef ARO_OSMESA_SYM
    }
  }
  if (api.handle == nullptr) return MakeError("libOSMesa.so.8 not found (install libosmesa6)");
  if (api.MakeCurrent == nullptr || api.GetProcAddress == nullptr ||
      (api.CreateContextAttribs == nullptr && api.CreateContextExt == nullptr)) {
    return MakeError("libOSMesa lacks its entry points");
  }
  return &api;
}

class OsmesaContext : public GlContext {
 public:
  ~OsmesaContext() override {
    if (context_ != nullptr) osmesa_->DestroyContext(context_);
  }

  Status MakeCurrent() override {
    if (!osmesa_->MakeCurrent(context_, buffer_.data(), GL_UNSIGNED_BYTE, width_, height_)) {
      return MakeError("OSMesaMakeCurrent failed");
    }
    return Status::Ok();
  }

  Status Init(const OsmesaApi* api, int width, int height) {
    osmesa_ = api;
    width_ = width;
    height_ = height;
    if (api->CreateContextAttribs != nullptr) {
      const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24,
                             OSMESA_STENCIL_BITS, 8, OSMESA_PROFILE, OSMESA_COMPAT_PROFILE,
                             0};
      context_ = api->CreateContextAttribs(attribs, nullptr);
    }
    if (context_ == nullptr && api->CreateContextExt != nullptr) {
      context_ = api->CreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
    }
    if (context_ == nullptr) return MakeError("OSMesaCreateContext failed");
    buffer_.assign(static_cast<size_t>(width_) * height_ * 4, 0);
    if (Status s = MakeCurrent(); !s.ok()) return s;
    backend_ = GlBackend::kOsmesa;
    platform_ = "osmesa";
    library_ = api->soname;
    gl_version_ = GlString(api->GetProcAddress, 0x1F02);
    gl_renderer_ = GlString(api->GetProcAddress, 0x1F01);
    if (gl_version_.empty()) return MakeError("osmesa: glGetString failed");
    mesa_ = true;
    return Status::Ok();
  }

 private:
  const OsmesaApi* osmesa_ = nullptr;
  OSMesaContext context_ = nullptr;
  std::vector<unsigned char> buffer_;
  int width_ = 0, height_ = 0;
};

Result<std::unique_ptr<GlContext>> CreateOsmesa(int width, int height) {
  auto api = LoadOsmesa();
  if (!api.ok()) return MakeError(api.error());
  auto context = std::make_unique<OsmesaContext>();
  if (Status s = context->Init(*api, width, height); !s.ok()) return MakeError(s.error());
  return std::unique_ptr<GlContext>(std::move(context));
}

// which library MuJoCo's loader bound its GL functions to (once per process)
struct LoaderState {
  std::mutex mutex;
  GlBackend bound = GlBackend::kAuto;  // kAuto: not yet
  bool bound_mesa = false;
};
LoaderState& Loader() {
  static auto* state = new LoaderState();
  return *state;
}

}  // namespace

const char* GlBackendName(GlBackend backend) {
  switch (backend) {
    case GlBackend::kAuto: return "auto";
    case GlBackend::kEgl: return "egl";
    case GlBackend::kOsmesa: return "osmesa";
  }
  return "?";
}

Result<GlBackend> ParseGlBackend(const std::string& name) {
  if (name == "auto") return GlBackend::kAuto;
  if (name == "egl") return GlBackend::kEgl;
  if (name == "osmesa") return GlBackend::kOsmesa;
  return MakeError("unknown GL backend '" + name + "' (auto, egl, osmesa)");
}

std::string GlContext::Describe() const {
  return platform_ + ", GL " + gl_version_ + ", " + gl_renderer_;
}

Result<std::unique_ptr<GlContext>> GlContext::Create(GlBackend requested, int width,
                                                     int height) {
  if (width < 1 || height < 1) return MakeError("GL context size must be positive");
  if (requested == GlBackend::kEgl) return CreateEgl();
  if (requested == GlBackend::kOsmesa) return CreateOsmesa(width, height);

  // auto: EGL, then OSMesa; once MuJoCo is bound to OSMesa in this process,
  // prefer it, since an EGL context would need the other loader
  {
    std::lock_guard<std::mutex> lock(Loader().mutex);
    if (Loader().bound == GlBackend::kOsmesa) {
      auto osmesa = CreateOsmesa(width, height);
      if (osmesa.ok()) return osmesa;
    }
  }
  auto egl = CreateEgl();
  if (egl.ok()) return egl;
  spdlog::info("render: EGL unavailable ({}); trying OSMesa", egl.error());
  auto osmesa = CreateOsmesa(width, height);
  if (osmesa.ok()) return osmesa;
  return MakeError("no offscreen GL context: " + egl.error() + "; OSMesa: " + osmesa.error());
}

GlBackend MujocoGlBinding() {
  std::lock_guard<std::mutex> lock(Loader().mutex);
  return Loader().bound;
}

Status GlContext::PrepareMujocoLoader() {
  LoaderState& state = Loader();
  std::lock_guard<std::mutex> lock(state.mutex);
  if (state.bound == GlBackend::kAuto) {
    // MuJoCo looks up eglGetProcAddress, then OSMesaGetProcAddress, then
    // glXGetProcAddressARB in the global scope: make our library global.
    // A libEGL linked into the executable would win over OSMesa.
    if (backend_ == GlBackend::kOsmesa) {
      void* self = dlopen(nullptr, RTLD_NOW);
      if (self != nullptr && dlsym(self, "eglGetProcAddress") != nullptr) {
        return MakeError("libEGL is linked into this program, so MuJoCo would load its GL "
                         "functions through EGL; OSMesa cannot be used here (use --gl egl)");
      }
    }
    if (dlopen(library_.c_str(), RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL) == nullptr) {
      return MakeError("cannot promote " + library_ + " to global scope");
    }
    state.bound = backend_;
    state.bound_mesa = mesa_;
    return Status::Ok();
  }
  if (state.bound == backend_) return Status::Ok();
  // OSMesa's entry points are libglapi stubs that dispatch to whatever Mesa
  // context is current, EGL ones included; the reverse does not hold
  if (state.bound == GlBackend::kOsmesa && mesa_) return Status::Ok();
  return MakeError(std::string("MuJoCo's GL functions in this process are bound to ") +
                   GlBackendName(state.bound) + "; a " + GlBackendName(backend_) +
                   " context cannot be used (run it in a separate process)");
}

}  // namespace aro
