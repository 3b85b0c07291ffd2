// `aro export`: a trained policy as TorchScript for use outside aro
// (torch.jit.load in Python, or LibTorch), plus a JSON file that says what
// goes in and what comes out.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/command.h"
#include "app/policy_source.h"
#include "core/common/fs.h"
#include "core/rl/policy.h"
#include "core/rl/torchscript_export.h"
#include "core/sim/env.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

struct ExportArgs {
  std::string policy, out;
};

// an actuator's name; an unnamed one (Gym's MJCF files) by its joint
std::string ActuatorName(const mjModel* m, int i) {
  if (const char* name = mj_id2name(m, mjOBJ_ACTUATOR, i)) return name;
  if (m->actuator_trntype[i] == mjTRN_JOINT)
    if (const char* joint = mj_id2name(m, mjOBJ_JOINT, m->actuator_trnid[2 * i])) return joint;
  return "actuator " + std::to_string(i);
}

// what a user of the exported module needs to know: the robot, the meaning
// of each observation index, the actuator of each action index and its bounds
nlohmann::json ExportMetadata(const PolicySource& source, const Policy& policy, const Env& env) {
  const PolicyInfo& info = policy.info();
  std::vector<std::string> actuators;
  for (int i = 0; i < env.act_dim(); ++i) actuators.push_back(ActuatorName(env.model(), i));
  return {
      {"format", 1},
      {"robot", info.robot},
      {"gym_id", env.spec().gym_id},
      {"obs_dim", info.obs_dim},
      {"act_dim", info.act_dim},
      {"observation", env.spec().obs_labels},
      {"actions", actuators},
      {"action_low", info.action_low},
      {"action_high", info.action_high},
      {"hidden", info.hidden},
      {"step", info.step},
      {"source", source.file},
      {"usage",
       "policy = torch.jit.load(FILE.pt); action = policy(obs): obs is a float tensor [obs_dim] "
       "or [N, obs_dim], action the deterministic action in the env's units, same dtype"}};
}

// FILE.pt -> FILE.json
std::string MetadataPath(const std::string& out) {
  return fs::path(out).replace_extension(".json").string();
}

int Export(const ExportArgs& a) {
  if (fs::path(a.out).extension() == ".json")
    return std::fprintf(stderr, "aro export: --out names the TorchScript file (FILE.pt)\n"), 2;
  auto source = ResolvePolicy(a.policy);
  if (!source) return std::fprintf(stderr, "aro export: %s\n", source.error().c_str()), 2;
  auto policy = Policy::Load(source->file);
  if (!policy) return std::fprintf(stderr, "aro export: %s\n", policy.error().c_str()), 2;
  auto env = Env::Create(source->robot);
  if (!env) return std::fprintf(stderr, "aro export: %s\n", env.error().c_str()), 2;
  if ((*env)->obs_dim() != policy->obs_dim() || (*env)->act_dim() != policy->act_dim()) {
    std::fprintf(stderr, "aro export: %s does not fit the robot %s\n", source->file.c_str(),
                 source->robot.c_str());
    return 2;
  }
  const std::string metadata = ExportMetadata(*source, *policy, **env).dump(2) + "\n";
  if (fs::path(a.out).has_parent_path()) {
    if (Status s = MakeDirs(fs::path(a.out).parent_path().string()); !s)
      return std::fprintf(stderr, "aro export: %s\n", s.error().c_str()), 2;
  }
  if (Status s = ExportTorchScript(*policy, metadata, a.out); !s)
    return std::fprintf(stderr, "aro export: %s\n", s.error().c_str()), 3;
  const std::string json = MetadataPath(a.out);
  if (Status s = WriteFileAtomic(json, metadata); !s)
    return std::fprintf(stderr, "aro export: %s\n", s.error().c_str()), 3;
  std::printf("policy %s (%s, step %lld)\nTorchScript: %s\nmetadata: %s\n", source->file.c_str(),
              source->robot.c_str(), static_cast<long long>(policy->info().step), a.out.c_str(),
              json.c_str());
  return 0;
}

void SetUpExport(CLI::App& root, CommandContext& context) {
  auto* a = new ExportArgs();
  auto* cmd = root.add_subcommand(
      "export", "Write a trained policy as TorchScript (torch.jit.load) plus a JSON description");
  cmd->add_option("policy", a->policy,
                  "policy.bin / policy_best.bin, a training folder, a run folder (its best "
                  "candidate) or a run's candidate folder RUN/iter_II/cand_CC")
      ->required();
  cmd->add_option("--out", a->out,
                  "TorchScript file (.pt); the description goes beside it with .json")
      ->required();
  cmd->callback([&context, a] { context.exit_code = Export(*a); });
}

}  // namespace

ARO_REGISTER_COMMAND(43, SetUpExport);

}  // namespace aro
