#include "tests/support/test_support.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "core/common/mujoco_handlers.h"

namespace aro::testing {
namespace {

// install our MuJoCo handlers in every test binary before any test runs
struct HandlerInstaller {
  HandlerInstaller() { InstallMujocoHandlers(); }
} g_installer;

}  // namespace

const char kPointMassXml[] = R"(
<mujoco model="point_mass">
  <option timestep="0.02"/>
  <worldbody>
    <body name="mass">
      <joint name="x" type="slide" axis="1 0 0" damping="1"/>
      <geom type="sphere" size="0.05" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="x" ctrlrange="-1 1" ctrllimited="true" gear="2"/>
  </actuator>
</mujoco>
)";

mjModel* LoadModelFromString(const std::string& xml) {
  std::string dir = MakeTempDir("aro_model");
  std::string path = dir + "/model.xml";
  std::ofstream(path) << xml;
  char err[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof(err));
  std::filesystem::remove_all(dir);
  if (!m) ADD_FAILURE() << "MJCF did not compile: " << err;
  return m;
}

std::string MakeTempDir(const std::string& prefix) {
  std::string tmpl = (std::filesystem::temp_directory_path() / (prefix + "_XXXXXX")).string();
  char* made = mkdtemp(tmpl.data());
  return made ? std::string(made) : std::string();
}

std::string AroExecutable() {
  if (const char* env = std::getenv("ARO_EXE"); env && *env) return env;
  return ARO_EXE_PATH;
}

}  // namespace aro::testing
